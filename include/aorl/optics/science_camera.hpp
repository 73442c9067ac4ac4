#pragma once
// The science camera: the focal-plane image of the corrected pupil field at a science wavelength (hcipy's
// FraunhoferPropagator with its matrix Fourier transform and make_focal_grid), with or without a perfect coronagraph
// (hcipy's PerfectCoronagraph of order 2: E -> E - A sum(A E) / sum(A^2), which removes the aperture's own mode),
// the Strehl ratio and the raw contrast curve: the azimuthal mean of the image over annuli [k - 0.5, k + 0.5) lambda/D,
// normalised to the peak of the unaberrated non-coronagraphic image.
//
// The transform is optics::mft's in real arithmetic, folded on the pupil grid's symmetry x_{N-1-i} = -x_i (half the
// products) and without its constant factors, which cancel in the normalisation; the coronagraphic field is the
// direct one less c x the aperture's own transform, so one transform gives both images. Images do not allocate.
//
// Not modelled: polychromatic light, detector noise, a real (Lyot, vortex) coronagraph's transmission.

#include <Eigen/Core>

#include "aorl/optics/mft.hpp"

namespace aorl::optics {

struct ScienceParams {
  double wavelength_m = 1.6e-6;     ///< Science wavelength, m.
  int focal_q = 2;                  ///< Focal pixels per lambda/D.
  double focal_num_airy = 10.0;     ///< Half-width of the focal field, lambda/D.
};

class ScienceCamera {
 public:
  /// The camera for the pupil transmission `aperture` (flat, iy * N + ix) on the N x N grid of diameter D. Throws
  /// aorl::Error for a wavelength <= 0 or a focal grid that is not a whole number of pixels.
  ScienceCamera(const ScienceParams& params, const Eigen::VectorXd& aperture, int samples, double diameter_m);

  const ScienceParams& params() const { return params_; }

  /// Focal pixel centres along one axis, lambda/D (rows = y, columns = x of the images).
  const Eigen::VectorXd& focal_axis_lambda_d() const { return focal_axis_; }

  /// Image of aperture x exp(i phase) (phase in rad at the science wavelength), with or without the coronagraph,
  /// divided by the peak of the unaberrated non-coronagraphic image. Does not allocate once `image` has its shape.
  void image(const Eigen::Ref<const Eigen::VectorXd>& phase_rad, bool coronagraph, Eigen::MatrixXd& image);

  /// One science frame: the direct image into `psf` and, if `coronagraph` is non-null, the coronagraphic one, both
  /// divided by the unaberrated peak; returns the Strehl ratio. Does not allocate once the images have their shape.
  double observe(const Eigen::Ref<const Eigen::VectorXd>& phase_rad, Eigen::MatrixXd& psf,
                 Eigen::MatrixXd* coronagraph);

  /// Strehl ratio |sum A exp(i phase)|^2 / (sum A)^2 (hcipy's get_strehl_from_pupil; equal to the image's value at
  /// the origin over the unaberrated peak).
  double strehl(const Eigen::Ref<const Eigen::VectorXd>& phase_rad) const;

  /// Annulus centres k = 1 .. K, lambda/D (K: the last annulus inside the field).
  const Eigen::VectorXd& separations_lambda_d() const { return separations_; }
  /// Pixels per annulus.
  const Eigen::VectorXd& annulus_pixels() const { return annulus_count_; }

  /// The azimuthal mean of `image` over each annulus (size K).
  void contrast_curve(const Eigen::MatrixXd& image, Eigen::Ref<Eigen::VectorXd> curve) const;

 private:
  ScienceParams params_;
  int samples_;
  Eigen::VectorXd aperture_;
  double aperture_sum_, aperture_sum2_;
  Eigen::VectorXd focal_axis_;
  // F = M E M^T with M(k, i) = exp(-2 pi i u_k x_i / D) (u in lambda/D), folded: for i < h = ceil(N/2) and
  // j = N-1-i, sum_i M(k, i) E_i = C (E_i + E_j) - i S (E_i - E_j), C = cos, S = sin (the middle pixel of an odd N
  // once, unpaired).
  void transform();  // field_real_/imag_ -> focal_real_/imag_
  int half_;
  Eigen::MatrixXd cos_, sin_, cos_t_, sin_t_;    // nf x h and h x nf
  Eigen::MatrixXd field_real_, field_imag_;      // N x N (rows y)
  Eigen::MatrixXd pr_, pi_, qr_, qi_;            // N x h folds along x, then h x nf folds along y
  Eigen::MatrixXd hr_, hi_, p2r_, p2i_, q2r_, q2i_;
  Eigen::MatrixXd focal_real_, focal_imag_;      // nf x nf
  Eigen::MatrixXd aperture_real_, aperture_imag_;  // the aperture's own transform
  double peak_ = 1.0;
  Eigen::MatrixXd coronagraph_work_;  // image(): the direct image beside a coronagraphic one
  Eigen::MatrixXi bin_;  // annulus of each focal pixel, -1 outside
  Eigen::VectorXd separations_, annulus_count_;
};

}  // namespace aorl::optics
