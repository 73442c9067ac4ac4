#pragma once
// The high-order closed loop: frozen-flow von Karman turbulence, a Gaussian deformable mirror, a Shack-Hartmann
// sensor and a science camera with a perfect coronagraph, behind the Environment contract (sizes from the scenario's
// [telescope], [atmosphere], [dm], [wfs] and [science] tables).
//
// Frame t (tau = loop.lag_frames; phases phi at 500 nm from the atmosphere, surfaces in m):
//   DM_t    = clip(DM_{t-1} + a_{t-tau}, +-dm.stroke_limit_um)     a_k = 0 for k < 0, um of surface per actuator
//   opd_t   = phi_t 500 nm / 2 pi - 2 surface(DM_t)                residual optical path, m
//   o_t     = SH(2 pi opd_t / lambda_wfs) + noise - SH(flat)       slopes, lambda/d (x slopes, then y slopes)
//   reward  = -|o_t|^2 / (n_slopes b^2)                             b = reward.scale, lambda/d
// Step::residual is o_t without noise, Step::disturbance the pseudo-open-loop slopes residual + D DM_t (D: the
// interaction matrix, the sensor's linear response; not a second sensor pass), Step::correction DM_t (um).
// The science camera images the residual at science.wavelength_m every science.every_frames frames into long
// exposures (with and without the coronagraph); residual_rms_nm() is the pupil's residual each frame.
// step() does not allocate or throw.

#include <cstdint>

#include <Eigen/Core>

#include "aorl/config/scenario.hpp"
#include "aorl/core/random.hpp"
#include "aorl/disturbance/phase_screen.hpp"
#include "aorl/loop/environment.hpp"
#include "aorl/optics/deformable_mirror.hpp"
#include "aorl/optics/science_camera.hpp"
#include "aorl/optics/shack_hartmann.hpp"

namespace aorl::loop {

class HighOrderEnvironment final : public Environment {
 public:
  /// Builds the loop (interaction matrix included). Throws aorl::Error if the scenario has no [telescope] table or
  /// its high-order settings do not fit together.
  explicit HighOrderEnvironment(const config::Scenario& scenario);

  std::size_t observation_size() const override { return static_cast<std::size_t>(sensor_.slopes_size()); }
  std::size_t action_size() const override { return static_cast<std::size_t>(dm_.actuators()); }
  double action_limit() const override { return scenario_.dm->action_limit_um; }
  std::size_t episode_length() const override { return static_cast<std::size_t>(scenario_.loop.episode_length); }
  double rate_hz() const override { return scenario_.loop.rate_hz; }

  const Eigen::VectorXd& reset(std::uint64_t seed) override;
  const Step& step(const Eigen::Ref<const Eigen::VectorXd>& action) override;
  const Step& current() const override { return step_; }

  const config::Scenario& scenario() const { return scenario_; }
  std::size_t frame() const { return frame_; }

  /// The interaction matrix D (slopes x actuators): lambda/d of slope per um of actuator command.
  const Eigen::MatrixXd& interaction_matrix() const { return interaction_; }
  /// Pupil transmission (flat, iy * N + ix).
  const Eigen::VectorXd& aperture() const { return aperture_; }

  /// The current frame's residual wavefront RMS over the pupil (aperture-weighted, piston removed), nm.
  double residual_rms_nm() const { return residual_rms_nm_; }
  /// The current frame's residual optical path, m (flat, iy * N + ix).
  const Eigen::VectorXd& residual_opd_m() const { return opd_; }
  /// Strehl ratio at the science wavelength of the last science frame.
  double strehl() const { return strehl_; }

  /// Science frames in the long exposures since the last reset() or clear_long_exposure().
  std::size_t science_frames() const { return science_frames_; }
  void clear_long_exposure();
  /// Long-exposure images (the mean of the science frames), normalised to the unaberrated peak.
  const Eigen::MatrixXd& long_exposure_psf() const { return long_psf_; }
  const Eigen::MatrixXd& long_exposure_coronagraph() const { return long_coronagraph_; }
  /// The raw contrast curve of the coronagraphic long exposure at camera().separations_lambda_d().
  void contrast_curve(Eigen::Ref<Eigen::VectorXd> curve) const;
  const optics::ScienceCamera& camera() const { return camera_; }

 private:
  void sense();

  config::Scenario scenario_;
  Eigen::VectorXd aperture_;
  disturbance::Atmosphere atmosphere_;
  optics::DeformableMirror dm_;
  optics::ShackHartmann sensor_;
  optics::ScienceCamera camera_;
  Eigen::MatrixXd interaction_;   // lambda/d per um
  Rng noise_rng_;
  Eigen::MatrixXd queue_;         // actuators x tau: a_k in column k mod tau
  Eigen::VectorXd position_um_;   // DM_t
  Eigen::VectorXd atmosphere_rad_, surface_m_, opd_, phase_, noise_free_, commands_m_;
  Eigen::MatrixXd image_, coronagraph_image_, long_psf_, long_coronagraph_;
  double aperture_sum_ = 0.0;
  double residual_rms_nm_ = 0.0, strehl_ = 1.0;
  bool clipped_ = false;
  std::size_t science_frames_ = 0;
  std::size_t frame_ = 0;
  Step step_;
};

}  // namespace aorl::loop
