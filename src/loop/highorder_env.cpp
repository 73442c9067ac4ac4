#include "aorl/loop/highorder_env.hpp"

#include <cmath>
#include <numbers>

#include "aorl/core/error.hpp"

namespace aorl::loop {
namespace {

const config::Scenario& checked(const config::Scenario& s) {
  if (!s.telescope || !s.atmosphere || !s.dm || !s.wfs || !s.science) {
    fail("scenario '{}': the high-order loop needs a [telescope] table (and takes [atmosphere], [dm], [wfs], "
         "[science])", s.name);
  }
  return s;
}

optics::DeformableMirrorParams mirror_params(const config::Scenario& s) {
  optics::DeformableMirrorParams p;
  p.actuators_across = s.dm->actuators_across;
  p.pitch_m = s.dm->pitch_m > 0.0 ? s.dm->pitch_m : s.telescope->diameter_m / (s.dm->actuators_across - 1);
  p.crosstalk = s.dm->crosstalk;
  return p;
}

}  // namespace

HighOrderEnvironment::HighOrderEnvironment(const config::Scenario& scenario)
    : scenario_(checked(scenario)),
      aperture_(optics::telescope_aperture(*scenario.telescope)),
      atmosphere_(scenario.telescope->pupil_samples, scenario.telescope->diameter_m / scenario.telescope->pupil_samples,
                  scenario.atmosphere->r0_m, scenario.atmosphere->outer_scale_m, scenario.atmosphere->layer,
                  1.0 / scenario.loop.rate_hz),
      dm_(mirror_params(scenario), scenario.telescope->pupil_samples, scenario.telescope->diameter_m),
      sensor_(scenario.wfs->sensor, aperture_, scenario.telescope->pupil_samples),
      camera_(scenario.science->camera, aperture_, scenario.telescope->pupil_samples, scenario.telescope->diameter_m) {
  const auto pixels = aperture_.size();
  const auto na = static_cast<Eigen::Index>(dm_.actuators());
  const auto ns = static_cast<Eigen::Index>(sensor_.slopes_size());
  interaction_ = optics::interaction_matrix(dm_, sensor_, scenario.wfs->wavelength_m, scenario.wfs->poke_nm * 1e-9) *
                 1e-6;  // per um
  queue_ = Eigen::MatrixXd::Zero(na, scenario.loop.lag_frames);
  position_um_ = Eigen::VectorXd::Zero(na);
  commands_m_ = Eigen::VectorXd::Zero(na);
  atmosphere_rad_.resize(pixels);
  surface_m_.resize(pixels);
  opd_.resize(pixels);
  phase_.resize(pixels);
  noise_free_.resize(ns);
  aperture_sum_ = aperture_.sum();
  const auto nf = camera_.focal_axis_lambda_d().size();
  image_.resize(nf, nf);
  coronagraph_image_.resize(nf, nf);
  long_psf_ = Eigen::MatrixXd::Zero(nf, nf);
  long_coronagraph_ = Eigen::MatrixXd::Zero(nf, nf);
  step_.observation.resize(ns);
  step_.residual.resize(ns);
  step_.disturbance.resize(ns);
  step_.correction.resize(na);
  step_.applied = Eigen::VectorXd::Zero(na);
}

void HighOrderEnvironment::clear_long_exposure() {
  long_psf_.setZero();
  long_coronagraph_.setZero();
  science_frames_ = 0;
}

const Eigen::VectorXd& HighOrderEnvironment::reset(std::uint64_t seed) {
  const RandomStreams streams(seed);
  atmosphere_.reset(seed);  // layer i from the stream "atmosphere" / i
  noise_rng_ = streams.stream("sensor_noise");
  queue_.setZero();
  position_um_.setZero();
  clipped_ = false;
  frame_ = 0;
  clear_long_exposure();
  step_.applied.setZero();
  step_.done = false;
  sense();
  return step_.observation;
}

const Step& HighOrderEnvironment::step(const Eigen::Ref<const Eigen::VectorXd>& action) {
  // act: a_t clipped to the action limit, queued for tau frames.
  const int tau = scenario_.loop.lag_frames;
  const double limit = scenario_.dm->action_limit_um;
  step_.applied = action.cwiseMax(-limit).cwiseMin(limit);
  queue_.col(static_cast<Eigen::Index>(frame_ % tau)) = step_.applied;
  // apply: DM_{t+1} = clip(DM_t + a_{t+1-tau}).
  ++frame_;
  if (frame_ >= static_cast<std::size_t>(tau)) {
    position_um_ += queue_.col(static_cast<Eigen::Index>((frame_ - tau) % tau));
  }
  clipped_ = false;
  const double stroke = scenario_.dm->stroke_limit_um;
  if (stroke > 0.0) {
    for (Eigen::Index k = 0; k < position_um_.size(); ++k) {
      if (std::abs(position_um_[k]) > stroke) {
        position_um_[k] = std::copysign(stroke, position_um_[k]);
        clipped_ = true;
      }
    }
  }
  sense();
  step_.done = frame_ >= episode_length();
  return step_;
}

void HighOrderEnvironment::sense() {
  // Turbulence and mirror: the residual optical path (the mirror's reflection doubles its surface).
  atmosphere_.phase(static_cast<std::int64_t>(frame_), atmosphere_rad_);
  commands_m_ = position_um_ * 1e-6;
  dm_.surface(commands_m_, surface_m_);
  const double rad_to_m = disturbance::kTurbulenceWavelengthM / (2.0 * std::numbers::pi);
  opd_ = atmosphere_rad_ * rad_to_m - 2.0 * surface_m_;
  const double mean = aperture_.dot(opd_) / aperture_sum_;
  residual_rms_nm_ = 1e9 * std::sqrt(std::max(0.0, aperture_.dot(opd_.cwiseAbs2()) / aperture_sum_ - mean * mean));

  // Sensor: noisy and noise-free slopes of the same images, less the flat reference.
  phase_ = opd_ * (2.0 * std::numbers::pi / scenario_.wfs->wavelength_m);
  sensor_.measure(phase_, &noise_rng_, step_.observation, &noise_free_);
  step_.observation -= sensor_.reference();
  step_.residual = noise_free_ - sensor_.reference();
  step_.disturbance = step_.residual;
  step_.disturbance.noalias() += interaction_ * position_um_;
  step_.correction = position_um_;
  const double b = scenario_.reward.scale;
  step_.reward = -step_.observation.squaredNorm() / (static_cast<double>(step_.observation.size()) * b * b);
  // Runaway: the stroke limit clipped the mirror, or the spots are on average past half their window.
  const double half_field = 0.5 * scenario_.wfs->sensor.detector_pixels * scenario_.wfs->sensor.pixel_scale_lambda_d;
  const double rms_slope = std::sqrt(step_.residual.squaredNorm() / static_cast<double>(step_.residual.size()));
  step_.runaway = clipped_ || rms_slope > 0.5 * half_field;

  // Science camera: Strehl and the long exposures every science.every_frames frames.
  if (frame_ % static_cast<std::size_t>(scenario_.science->every_frames) == 0) {
    phase_ = opd_ * (2.0 * std::numbers::pi / scenario_.science->camera.wavelength_m);
    const bool coronagraph = scenario_.science->coronagraph;
    strehl_ = camera_.observe(phase_, image_, coronagraph ? &coronagraph_image_ : nullptr);
    ++science_frames_;
    const double weight = 1.0 / static_cast<double>(science_frames_);  // running means
    long_psf_ += weight * (image_ - long_psf_);
    if (coronagraph) long_coronagraph_ += weight * (coronagraph_image_ - long_coronagraph_);
  }
}

void HighOrderEnvironment::contrast_curve(Eigen::Ref<Eigen::VectorXd> curve) const {
  if (science_frames_ == 0) {
    curve.setZero();
    return;
  }
  camera_.contrast_curve(long_coronagraph_, curve);
}

}  // namespace aorl::loop
