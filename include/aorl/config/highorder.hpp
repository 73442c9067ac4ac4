#pragma once
// The high-order loop's scenario tables: [telescope], [atmosphere] with [[atmosphere.layer]], [dm], [wfs] and
// [science]. A scenario is high-order when it has a [telescope] table; the other four then take their defaults when
// absent (docs/configuration.md, "High-order loop").

#include <vector>

#include "aorl/disturbance/phase_screen.hpp"
#include "aorl/optics/aperture.hpp"
#include "aorl/optics/science_camera.hpp"
#include "aorl/optics/shack_hartmann.hpp"

namespace aorl::config {

/// Turbulence: r0 and L0 of the whole atmosphere, split over frozen-flow layers by their Cn^2 weights.
struct AtmosphereParams {
  double r0_m = 0.15;                          ///< Fried parameter at 500 nm, m.
  double outer_scale_m = 25.0;                 ///< Outer scale L0, m.
  std::vector<disturbance::LayerParams> layer{disturbance::LayerParams{}};  ///< One 10 m/s layer by default.
};

/// The deformable mirror and its command limits.
struct DmParams {
  int actuators_across = 17;        ///< k, actuators along each axis.
  double pitch_m = 0.0;             ///< Actuator pitch, m; 0 = D / (k - 1) (the outer actuators on the pupil edge).
  double crosstalk = 0.15;          ///< Influence at the nearest neighbour.
  double action_limit_um = 1.0;     ///< Each incremental command is clipped to +-this, um of surface.
  double stroke_limit_um = 0.0;     ///< Each actuator's position is clipped to +-this, um of surface; 0 = unlimited.
};

/// The Shack-Hartmann sensor and the reconstructor built from its interaction matrix.
struct WfsParams {
  optics::ShackHartmannParams sensor;
  double wavelength_m = 0.7e-6;     ///< Sensing wavelength, m.
  double poke_nm = 10.0;            ///< Push-pull amplitude of the interaction matrix, nm of surface.
  /// Modes of the interaction matrix whose singular value is below this x the largest are filtered out.
  double reconstructor_threshold = 0.02;
};

/// The science camera.
struct ScienceCameraParams {
  optics::ScienceParams camera;
  bool coronagraph = true;          ///< Also image through a perfect coronagraph (the contrast curve).
  int every_frames = 1;             ///< Science images every this many frames (long exposures and contrast).
};

}  // namespace aorl::config
