#pragma once
/// @file footprint.hpp
/// The beam footprint (LidarConfig::footprint): a pixel is cast as a small fixed pattern of sub-rays over the beam's
/// Gaussian cross-section, and its returns are formed from the sub-ray hits, as a full-waveform sensor forms peaks
/// from the light the footprint's parts send back.
///
/// Geometry. The beam's intensity across its axis is a circular Gaussian whose width grows linearly from the exit
/// aperture: FWHM(R) = aperture + R * divergence_fwhm (OS1-128: 10 mm + 0.18 deg, about 10 cm at 30 m), i.e. a
/// standard deviation sigma(R) = sigma_a + R sigma_d with sigma = FWHM / (2 sqrt(2 ln 2)) = FWHM / 2.3548. A
/// sub-ray at pattern offset p (in units of sigma, x along the beam's horizontal axis e_h = d/d(azimuth), y along
/// its vertical axis e_v, both unit and normal to the beam) leaves the beam origin displaced by sigma_a p and is
/// turned from the beam by the small angle sigma_d p, so at range R it lies sigma(R) p off the beam's axis.
///
/// Pattern. Points of a hexagonal lattice whose outermost ring lies at 2 sigma (the 1/e^2 intensity radius, the
/// usual "beam radius"), with a vertex on the horizontal axis (angles 0, 60, ..., 300 deg from e_h):
///   7 sub-rays:  the centre and 6 at 2 sigma;
///   19 sub-rays: the centre, 6 at sigma (0, 60, .. deg), 6 at sqrt(3) sigma (30, 90, .. deg), 6 at 2 sigma (0, 60, ..).
/// Sub-ray 0 is the centre: exactly the pixel's one ray without a footprint. Each sub-ray's weight is the Gaussian's
/// energy inside its Voronoi cell of the pattern (the outer cells reach to infinity), so the weights sum to 1.
///
/// Returns. The hits are sorted by range and split where consecutive ranges lie more than min_separation apart;
/// each group is one peak, at the signal-weighted mean range of its sub-rays (a mixed point where surfaces closer
/// than min_separation merge), with signal sum(w rho cos a / R^2) over its sub-rays and effective reflectivity
/// sum(w rho). The strongest peak is the first return and the second strongest the second (Ouster's default
/// return_order STRONGEST_TO_WEAKEST); further peaks are dropped, as the sensor reports at most two.

#include <cstdint>
#include <span>
#include <vector>

namespace kf::sim {

/// sigma / FWHM of a Gaussian: 1 / (2 sqrt(2 ln 2)).
inline constexpr double kSigmaPerFwhm = 1.0 / 2.3548200450309493;

/// One sub-ray of the footprint pattern.
struct SubRay {
  double x = 0.0;       ///< offset along the beam's horizontal axis e_h [sigma]
  double y = 0.0;       ///< offset along the beam's vertical axis e_v [sigma]
  double weight = 0.0;  ///< the Gaussian's energy in its Voronoi cell (the pattern's weights sum to 1)
};

/// The fixed pattern of @p count sub-rays (7 or 19; see the file comment), centre first; throws
/// std::invalid_argument for another count.
const std::vector<SubRay>& footprint_pattern(int count);

/// One sub-ray's hit, as returns are formed from it.
struct SubRayHit {
  float range = 0;          ///< [m] from the lidar origin (t + n)
  float weight = 0;         ///< the sub-ray's weight (SubRay::weight)
  float reflectivity = 0;   ///< the hit object's reflectivity [%]
  float cos_incidence = 1;  ///< cosine of the incidence angle, at least 1e-3
  int sub_ray = 0;          ///< index in the pattern
};

/// One return formed from a group of sub-ray hits.
struct FootprintReturn {
  double range = 0.0;         ///< [m] the signal-weighted mean range of the group's sub-rays (noiseless)
  double weight = 0.0;        ///< the group's share of the beam, sum of w
  double reflectivity = 0.0;  ///< the effective reflectivity the sensor sees, sum of w rho [%]
  double signal = 0.0;        ///< sum of w rho cos a / R^2 [% / m^2]: orders the returns
  int dominant = -1;          ///< index into the hits of the sub-ray with the largest share of the signal
};

/// Forms up to two returns from one pixel's sub-ray hits (misses left out), strongest first: @p hits is sorted by
/// range in place (ties by sub-ray index) and FootprintReturn::dominant indexes the sorted order. Peaks whose
/// consecutive ranges lie more than @p min_separation [m] apart are separate returns; @p out gets the strongest
/// two (ties: the nearer first). Returns how many (0, 1 or 2).
int form_returns(std::span<SubRayHit> hits, double min_separation, FootprintReturn (&out)[2]);

}  // namespace kf::sim
