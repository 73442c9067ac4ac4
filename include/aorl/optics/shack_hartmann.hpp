#pragma once
// A Shack-Hartmann wavefront sensor: n x n lenslets across the pupil, each imaging its part of the pupil field onto
// its own detector window (Fraunhofer, by a matrix Fourier transform per lenslet), the centre of gravity per valid
// lenslet, photon (Poisson; normal above 10 photons) and read (Gaussian) noise from a flux. Slopes are spot positions
// in lambda/d at the sensing wavelength (d the lenslet pitch); 1 lambda/d is F lambda at the lenslet focal plane
// (hcipy reports metres there: multiply by F lambda, 35 um for hcipy's tutorial F = 50 at 0.7 um). They are not
// reference-subtracted; reference() gives the flat-wavefront slopes.
//
// Each lenslet window holds only its own light: unlike hcipy's full-plane Fresnel propagation no light spills into
// a neighbour's window, and the spot's wings beyond the window are lost. Not modelled: detector pixel response,
// charge diffusion, a background, the lenslets' own aberrations.

#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "aorl/core/random.hpp"
#include "aorl/optics/deformable_mirror.hpp"

namespace aorl::optics {

struct ShackHartmannParams {
  int lenslets = 16;                  ///< n, lenslets across the pupil diameter.
  bool lenslet_on_axis = false;       ///< false: lenslet edges on the pupil edge (Fried); true: a lenslet centred on
                                      ///< the axis (hcipy's SquareShackHartmannWavefrontSensorOptics).
  int detector_pixels = 8;            ///< Detector pixels across one lenslet window.
  double pixel_scale_lambda_d = 0.5;  ///< Detector pixel, lambda/d (0.5: Nyquist sampled spots).
  double valid_threshold = 0.5;       ///< A lenslet is valid if its flat-wavefront flux is >= this x the largest.
  double photons_per_frame = 0.0;     ///< Photons per frame over the whole pupil; 0 = noise-free.
  double read_noise_e = 0.0;          ///< Read noise per pixel, electrons RMS (used when photons_per_frame > 0).
};

class ShackHartmann {
 public:
  /// The sensor on the N x N pupil grid with transmission `aperture` (flat, iy * N + ix). Throws aorl::Error naming
  /// the key if N is not a multiple of n ("wfs.lenslets"), n < 1, or the detector settings are not positive.
  ShackHartmann(const ShackHartmannParams& params, const Eigen::VectorXd& aperture, int samples);

  const ShackHartmannParams& params() const { return params_; }
  /// N, pupil pixels across.
  int samples() const { return samples_; }
  /// Number of valid lenslets; slopes hold 2 x valid values: all x-slopes, then all y-slopes.
  int valid() const { return static_cast<int>(valid_.size()); }
  int slopes_size() const { return 2 * valid(); }
  /// Pupil-plane centre (m, relative to the pupil grid's pixel units) of valid lenslet i: (x, y) in pixels of the
  /// pupil grid from its centre.
  Eigen::Vector2d lenslet_centre_px(int i) const;

  /// Flat-wavefront slopes (lambda/d), noise-free.
  const Eigen::VectorXd& reference() const { return reference_; }

  /// Slopes (lambda/d) of the field aperture x exp(i phase) (phase in rad at the sensing wavelength). With `noise`
  /// non-null and photons_per_frame > 0 the images get photon and read noise from that stream; `noise_free`, if
  /// given (sized slopes_size()), receives the slopes of the same images before the noise. Does not allocate.
  void measure(const Eigen::Ref<const Eigen::VectorXd>& phase_rad, Rng* noise, Eigen::Ref<Eigen::VectorXd> slopes,
               Eigen::VectorXd* noise_free = nullptr);

 private:
  void centroid(const Eigen::MatrixXd& image, double& x, double& y) const;
  double detect(Rng& rng, double mean);  // a pixel's photon and read noise, electrons
  double normal(Rng& rng);               // standard normal deviates, two per polar-method draw

  struct Lenslet {
    int x0, y0;     // first pupil pixel of the window (may be outside the grid)
    double flux;    // sum of aperture^2 inside the grid
  };
  ShackHartmannParams params_;
  int samples_;
  int pupil_pixels_;  // p = N / n
  Eigen::VectorXd aperture_;
  std::vector<Lenslet> valid_;
  Eigen::MatrixXcd w_;            // q x p transform matrix
  Eigen::VectorXd positions_;     // detector pixel centres, lambda/d
  double photons_per_unit_ = 0.0; // photons per unit of |E_f|^2 for the configured flux
  Eigen::VectorXd reference_;
  Eigen::MatrixXcd field_, half_, focal_;  // work
  Eigen::MatrixXd image_;
  std::vector<double> w_real_, w_imag_, work_;  // W split in real and imaginary parts (q x p), and scratch
  double spare_ = 0.0;
  bool has_spare_ = false;
};

/// The interaction matrix by push-pull pokes of +-amplitude_m (m of surface) on each actuator, noise-free: column k
/// is (s(+a) - s(-a)) / (2 a), lambda/d per metre of surface, rows as the sensor's slopes. The phase of a surface is
/// 4 pi surface / wavelength_m (reflection).
Eigen::MatrixXd interaction_matrix(DeformableMirror& dm, ShackHartmann& sensor, double wavelength_m,
                                   double amplitude_m);

}  // namespace aorl::optics
