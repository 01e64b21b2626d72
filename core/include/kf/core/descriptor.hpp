#pragma once
/// @file descriptor.hpp
/// Scan descriptors phi: scan -> unit vector in R^256 such that more overlap means smaller Euclidean distance
/// (paper Sec. IV-A; DESIGN.md Sec. 5 "Descriptor"). One interface, one name table (descriptors(), registry.hpp;
/// the list is in descriptor_table.cpp, above every descriptor's file), so a learned OverlapTransformer-style
/// descriptor (learned_descriptor.hpp) sits beside the training-free default without this file naming it.
///
/// The default, "polar_histogram", is yaw invariant by construction: no feature bins points by azimuth. Rotating
/// the scan about the sensor z axis only rounds differently (changes below 1e-4). Points are binned by
/// horizontal range r = sqrt(x^2 + y^2), height z and the elevation tangent z / r; azimuth theta = atan2(y, x)
/// enters only through the magnitudes of azimuthal Fourier coefficients, which a rotation leaves unchanged.
///
/// Layout of the 256 dimensions (each block is a non-negative vector; see PolarHistogramDescriptor):
///   [0, 128)   A  side view: 2-D histogram over 16 horizontal range rings x 8 height bands, ring-major
///                 (index 8 * ring + band). Rings are log-spaced between min_range_m and max_range_m,
///                 bands uniform in z between z_min_m and z_max_m (sensor frame); values outside clamp into the
///                 first / last ring or band.
///   [128, 240) B  azimuthal structure: per ring (16, same rings as A) the magnitudes |sum w e^{i k theta}| of
///                 the harmonics k = 1..7, ring-major (index 128 + 7 * ring + (k - 1)).
///   [240, 255) C  elevation profile: histogram over 15 bands uniform in tan(elevation) = z / r over
///                 [-45, +45] deg (steeper points clamp into the end bands), so OS0-32 (90 deg FOV) and
///                 OS1-128 (42 deg) fill the same bands where their fields of view overlap.
///   [255]      E  empty flag: 0 for any scan with a valid point; 1 for a scan without any.
/// Binning is linear ("soft"): a point splits its weight between the two nearest bin centres along each axis, so
/// the descriptor changes continuously with the points. Each point weighs w = 1 in A and B (DescriptorConfig::weight
/// "unit", the default) or w = clamp(r, min_range_m, max_range_m) / max_range_m ("range": ground returns thin out
/// as 1/r and this evens them out over the rings, but it leans on the few far returns that a short-range sensor's
/// dropouts thin anew every scan), and 1 in C. With W the total weight, W_j the weight of ring j (its row of A) and n the number of valid points:
///   A = sqrt(0.60 * a / W)            for the weight a of each (ring, band) bin (Hellinger; squares sum to 0.60)
///   B = sqrt(0.30 / 7) * |c_jk| / sqrt(W_j * W), c_jk = sum over ring j of w e^{i k theta}: the ring's
///       anisotropy |c_jk| / W_j in [0, 1] weighted by sqrt(W_j / W) (squares sum to at most 0.30; linear in
///       |c_jk|, so a nearly isotropic ring is not blown up by a square root)
///   C = sqrt(0.10 * e / n)            for the count e of each elevation band (squares sum to 0.10)
/// then one L2 normalisation over the whole vector. All entries are >= 0, so two scans are at most sqrt(2)
/// apart, and an empty scan (no finite, non-zero point) is the fixed unit vector e_255, exactly sqrt(2) from every
/// non-empty scan (no overlap, largest distance). One pass over the points (the per-point binning two points per
/// SSE2 step, bit-identical to the scalar pass), no heap allocation but the result; bench/descriptor_bench
/// measures its cost.

#include "kf/core/geometry.hpp"
#include "kf/core/registry.hpp"

#include <memory>
#include <span>
#include <string>
#include <vector>

namespace kf {

/// Maps a scan to a unit descriptor. Implementations are immutable after construction; compute() is const and
/// thread-safe.
class ScanDescriptor {
 public:
  virtual ~ScanDescriptor() = default;
  /// Descriptor of one scan: dimension() floats, unit L2 norm.
  /// @param points_sensor  the scan's points [m] in the sensor frame, already deskewed; non-finite and all-zero
  ///                       points (no return) are skipped
  virtual std::vector<float> compute(std::span<const Vec3d> points_sensor) const = 0;
  /// Name in the descriptor table (descriptors()), for reports.
  virtual const char* name() const = 0;
  /// Length of the descriptor (256).
  virtual int dimension() const = 0;
};

/// Euclidean distance ||a - b|| between two descriptors (in [0, 2] for unit ones). Throws std::invalid_argument
/// when the lengths differ.
float descriptor_distance(std::span<const float> a, std::span<const float> b);

/// Names make_descriptor accepts, in table order (the first is the default): descriptors().names().
const std::vector<std::string>& descriptor_names();

/// Options of every descriptor in the table; only the chosen type's fields are used.
struct DescriptorConfig {
  std::string type = "polar_histogram";  ///< one of descriptor_names()
  double min_range_m = 1.0;     ///< polar_histogram: inner edge of the log-spaced rings [m]
  double max_range_m = 80.0;    ///< polar_histogram: outer edge of the rings [m]; also the weight scale
  double z_min_m = -3.0;        ///< polar_histogram: lower edge of the height bands, sensor frame [m]
  double z_max_m = 5.0;         ///< polar_histogram: upper edge of the height bands, sensor frame [m]
  /// polar_histogram: a point's weight in A and B: "unit", 1 (the default: sensor-agnostic, its distance against
  /// true displacement is within 1.1x between OS0-32 and OS1-128 and its standstill noise floor 2-2.5x lower), or
  /// "range", clamp(r, min_range, max_range) / max_range (the original weighting, up to 1.7x the OS1-128's
  /// distance on the OS0-32; reports/tradeoffs/unit_weight/README.md)
  std::string weight = "unit";
  std::string weights;          ///< learned: weights file (relative to the working directory); empty = the
                                ///< shipped core/models/learned_descriptor.pt (learned_descriptor.hpp)
  int rows = 32;                ///< learned: range image rows (elevation bins over [-45, 45] deg)
  int columns = 256;            ///< learned: range image columns (azimuth bins); the weights must match both

  template <class V> void fields(V& v) {
    v.choice("type", type, descriptor_names());
    v.num("min_range", min_range_m, 0.1, 100.0, "m");
    v.num("max_range", max_range_m, 1.0, 1000.0, "m");
    v.num("z_min", z_min_m, -100.0, 100.0, "m");
    v.num("z_max", z_max_m, -100.0, 100.0, "m");
    v.choice("weight", weight, {"range", "unit"});
    v.text("weights", weights);
    v.num("rows", rows, 16, 256, "");
    v.num("columns", columns, 8, 4096, "");
  }
};

/// The training-free default; see the file comment for the layout.
class PolarHistogramDescriptor final : public ScanDescriptor {
 public:
  static constexpr int kRings = 16;        ///< horizontal range rings (A, B)
  static constexpr int kHeightBands = 8;   ///< height bands (A)
  static constexpr int kHarmonics = 7;     ///< azimuthal harmonics k = 1..kHarmonics (B)
  static constexpr int kElevationBands = 15;  ///< tan(elevation) bands over [-45, 45] deg (C)
  static constexpr int kOffsetA = 0;
  static constexpr int kOffsetB = kOffsetA + kRings * kHeightBands;   // 128
  static constexpr int kOffsetC = kOffsetB + kRings * kHarmonics;     // 240
  static constexpr int kOffsetEmpty = kOffsetC + kElevationBands;     // 255
  static constexpr int kDimension = kOffsetEmpty + 1;                 // 256

  /// Throws std::invalid_argument naming the field when min_range_m >= max_range_m or z_min_m >= z_max_m.
  explicit PolarHistogramDescriptor(const DescriptorConfig& config = {});
  std::vector<float> compute(std::span<const Vec3d> points_sensor) const override;
  static constexpr const char* kName = "polar_histogram";
  const char* name() const override { return kName; }
  int dimension() const override { return kDimension; }

 private:
  DescriptorConfig config_;
};

/// The descriptor table: name, description, options and factory of each (registry.hpp).
using DescriptorRegistry = Registry<std::unique_ptr<ScanDescriptor>(const DescriptorConfig&)>;
/// The table, in order "polar_histogram", "learned"; add() registers another descriptor (tests, extensions).
DescriptorRegistry& descriptors();

/// Builds the descriptor config.type names. Throws std::invalid_argument naming "descriptor.type", the value
/// and the allowed names for an unknown type, or naming the field for a bad option.
std::unique_ptr<ScanDescriptor> make_descriptor(const DescriptorConfig& config = {});

}  // namespace kf
