#pragma once
// The high-order loop's keys ([telescope], [[atmosphere.layer]], [dm], [wfs], [science]): one list, read, written
// and documented by the same visitors as the other scenario keys (scenario.cpp includes this file inside its
// anonymous namespace, after kInf). Each table is optional; complete_highorder() fills the absent ones of a
// high-order scenario and checks what spans tables.

template <typename V>
void visit_telescope(V& v, optics::TelescopeParams& p) {
  v.number("diameter_m", p.diameter_m, 1e-3, 1e3, "Pupil diameter D, m.");
  v.integer("pupil_samples", p.pupil_samples, 8, 1024, "N, pupil pixels across D (64-256).");
  v.number("obstruction_ratio", p.obstruction_ratio, 0.0, 0.95, "Central obstruction diameter / D.");
  v.integer("spiders", p.spiders, 0, 16, "Spider arms, equally spaced in angle.");
  v.number("spider_width_m", p.spider_width_m, 0.0, 10.0, "Full width of each spider arm, m.");
  v.number("spider_angle_deg", p.spider_angle_deg, -360.0, 360.0, "Angle of the first arm from +x, degrees.");
  v.integer("supersampling", p.supersampling, 1, 16, "Sub-samples per pixel and axis of the grey pupil (1 = binary).");
}

template <typename V>
void visit_layer(V& v, disturbance::LayerParams& p) {
  v.number("cn2_weight", p.cn2_weight, 0.0, 1e6, "Relative Cn^2 weight (the weights are normalised).");
  v.number("velocity_mps", p.velocity_mps, 0.0, 1e3,
           "Wind speed, m/s (at most one pupil pixel per frame, i.e. D / (N dt)).");
  v.number("direction_deg", p.direction_deg, -360.0, 360.0,
           "Wind direction from +x towards +y, degrees; 0: phi(x, t) = phi(x + v t, 0), the pattern moves to -x.");
}

template <typename V>
void visit_atmosphere(V& v, AtmosphereParams& p) {
  v.number("r0_m", p.r0_m, 1e-4, 1e3, "Fried parameter at 500 nm, m.");
  v.number("outer_scale_m", p.outer_scale_m, 1e-2, 1e6, "Outer scale L0 of the von Karman spectrum, m.");
  v.table_array("layer", p.layer, [&](disturbance::LayerParams& l) { visit_layer(v, l); });
}

template <typename V>
void visit_dm(V& v, DmParams& p) {
  v.integer("actuators_across", p.actuators_across, 2, 256, "k, actuators along each axis.");
  v.number("pitch_m", p.pitch_m, 0.0, 1e3, "Actuator pitch, m; 0 = D / (k - 1).");
  v.number("crosstalk", p.crosstalk, 1e-3, 0.99, "Gaussian influence at the nearest neighbour.");
  v.number("action_limit_um", p.action_limit_um, 0.0, 1e3, "Incremental commands clipped to +-this, um of surface.");
  v.number("stroke_limit_um", p.stroke_limit_um, 0.0, 1e3,
           "Actuator positions clipped to +-this, um of surface; 0 = unlimited.");
}

template <typename V>
void visit_wfs(V& v, WfsParams& p) {
  v.integer("lenslets", p.sensor.lenslets, 1, 256, "n, lenslets across D; must divide telescope.pupil_samples.");
  v.flag("lenslet_on_axis", p.sensor.lenslet_on_axis,
         "true: a lenslet centred on the axis (hcipy's square SH); false: lenslet edges on the pupil edge.");
  v.integer("detector_pixels", p.sensor.detector_pixels, 2, 64, "Detector pixels across one lenslet.");
  v.number("pixel_scale_lambda_d", p.sensor.pixel_scale_lambda_d, 1e-3, 10.0, "Detector pixel, lambda/d.");
  v.number("valid_threshold", p.sensor.valid_threshold, 0.0, 1.0,
           "Lenslets with less than this x the largest flat-wavefront flux are not used.");
  v.number("photons_per_frame", p.sensor.photons_per_frame, 0.0, 1e15,
           "Photons per frame over the pupil (photon noise); 0 = noise-free.");
  v.number("read_noise_e", p.sensor.read_noise_e, 0.0, 1e6, "Read noise per pixel, electrons RMS.");
  v.number("wavelength_m", p.wavelength_m, 1e-7, 1e-4, "Sensing wavelength, m.");
  v.number("poke_nm", p.poke_nm, 1e-3, 1e4, "Push-pull poke of the interaction matrix, nm of surface.");
  v.number("reconstructor_threshold", p.reconstructor_threshold, 0.0, 1.0,
           "Modes with a singular value below this x the largest are filtered out of the reconstructor.");
}

template <typename V>
void visit_science(V& v, ScienceCameraParams& p) {
  v.number("wavelength_m", p.camera.wavelength_m, 1e-7, 1e-4, "Science wavelength, m.");
  v.integer("focal_q", p.camera.focal_q, 1, 16, "Focal pixels per lambda/D.");
  v.number("focal_num_airy", p.camera.focal_num_airy, 1.0, 256.0, "Half-width of the focal field, lambda/D.");
  v.flag("coronagraph", p.coronagraph, "Also image through a perfect coronagraph (raw contrast).");
  v.integer("every_frames", p.every_frames, 1, 1000000, "Science images every this many frames.");
}

template <typename V>
void visit_highorder(V& v, Scenario& s) {
  v.optional_table("telescope", s.telescope, [&](optics::TelescopeParams& p) { visit_telescope(v, p); });
  v.optional_table("atmosphere", s.atmosphere, [&](AtmosphereParams& p) { visit_atmosphere(v, p); });
  v.optional_table("dm", s.dm, [&](DmParams& p) { visit_dm(v, p); });
  v.optional_table("wfs", s.wfs, [&](WfsParams& p) { visit_wfs(v, p); });
  v.optional_table("science", s.science, [&](ScienceCameraParams& p) { visit_science(v, p); });
}

// Fills the absent tables of a high-order scenario with their defaults and checks what spans tables.
inline void complete_highorder(Scenario& s, const std::string& source) {
  if (!s.telescope) {
    const char* stray = s.atmosphere ? "atmosphere" : s.dm ? "dm" : s.wfs ? "wfs" : s.science ? "science" : nullptr;
    if (stray) fail("{}: table [{}] belongs to the high-order loop, which needs a [telescope] table", source, stray);
    return;
  }
  if (!s.atmosphere) s.atmosphere.emplace();
  if (!s.dm) s.dm.emplace();
  if (!s.wfs) s.wfs.emplace();
  if (!s.science) s.science.emplace();
  const int n = s.telescope->pupil_samples;
  const int lenslets = s.wfs->sensor.lenslets;
  if (n % lenslets != 0) {
    fail("{}: key 'wfs.lenslets' = {} does not fit the pupil: it must divide telescope.pupil_samples = {}", source,
         lenslets, n);
  }
  if (s.wfs->sensor.lenslet_on_axis && (n / lenslets) % 2 != 0) {
    fail("{}: key 'wfs.lenslet_on_axis' = true needs an even number of pupil pixels per lenslet, got {} "
         "(telescope.pupil_samples / wfs.lenslets)", source, n / lenslets);
  }
  if (s.atmosphere->layer.empty()) fail("{}: key 'atmosphere.layer' has no layer", source);
  double total = 0.0;
  const double pixel_m = s.telescope->diameter_m / n;
  for (std::size_t i = 0; i < s.atmosphere->layer.size(); ++i) {
    const auto& layer = s.atmosphere->layer[i];
    total += layer.cn2_weight;
    // A layer may move at most one pupil pixel per frame along each axis: the screen extends one line per frame.
    const double angle = layer.direction_deg * 3.14159265358979323846 / 180.0;
    const double per_frame = layer.velocity_mps * std::fmax(std::abs(std::cos(angle)), std::abs(std::sin(angle))) /
                             (s.loop.rate_hz * pixel_m);
    if (per_frame > 1.0) {
      fail("{}: key 'atmosphere.layer.{}.velocity_mps' = {} crosses {:.3g} pupil pixels per frame; the screen "
           "extends by one pixel per frame, so at most {:.4g} m/s at loop.rate_hz = {} and {} m pixels",
           source, i, layer.velocity_mps, per_frame, pixel_m * s.loop.rate_hz, s.loop.rate_hz, pixel_m);
    }
  }
  if (!(total > 0.0)) {
    fail("{}: the atmosphere.layer cn2_weight values sum to {}, not a positive number", source, total);
  }
  if (s.loop.lag_jitter_frames > 0) {
    fail("{}: key 'loop.lag_jitter_frames' = {}: the high-order loop has a fixed lag only", source,
         s.loop.lag_jitter_frames);
  }
}
