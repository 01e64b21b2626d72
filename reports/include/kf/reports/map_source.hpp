#pragma once
/// @file map_source.hpp
/// What `kfsim render` draws, read from a folder kfsim wrote:
///   dataset folder (kfsim simulate): scans/NNNNNN.pcd (organised, sensor frame, NaN or zero for no return) and
///     poses_tum.txt (ground-truth T_world_sensor, one line per scan, in scan order). Every k-th scan is
///     transformed by its pose, voxel-filtered and merged into the map; those scans are drawn as keyframe axes
///     and the whole pose file as the ground-truth line.
///   run folder (kfsim run): estimate_tum.txt and groundtruth_tum.txt (both required); the keyframe axes from
///     scans.csv (rows with keyframe_added = 1, matched to the estimate by stamp_ns), when it has those columns;
///     the map from keyframes/*.pcd, when that folder exists: each cloud is transformed by its PCD VIEWPOINT
///     (T_world_sensor in the estimate's frame; identity when the points are already in that frame).
///     The estimate, its keyframes and its map are drawn after the position + yaw alignment to ground truth
///     that the 4-DoF ATE uses (align = "yaw"), the rigid one of the SE(3) ATE ("se3"), or as they are ("none").

#include <filesystem>
#include <stdexcept>
#include <string>
#include <vector>

#include "kf/core/geometry.hpp"
#include "kf/reports/render.hpp"

namespace kf::reports {

/// A folder or file that cannot be read as a map source; the message names the path (and line or field).
class MapSourceError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// How a map is assembled from a folder.
struct MapSourceOptions {
  int max_keyframes = 100;   ///< dataset: at most this many scans go into the map (every k-th, k chosen so)
  int every = 0;             ///< dataset: use every k-th scan; 0 = from max_keyframes
  double voxel_size_m = 0.2;  ///< voxel filter of each scan and of the merged map [m]; 0 = none
  double min_range_m = 0.3;  ///< dataset: returns nearer the sensor than this are dropped [m]
  std::string align = "yaw";  ///< run: "yaw" (position + yaw alignment to ground truth), "se3" or "none"

  template <class V> void fields(V& v) {
    v.num("max_keyframes", max_keyframes, 1, 100000, "");
    v.num("every", every, 0, 100000, "");
    v.num("voxel_size", voxel_size_m, 0.0, 100.0, "m");
    v.num("min_range", min_range_m, 0.0, 100.0, "m");
    v.choice("align", align, {"yaw", "se3", "none"});
  }
};

/// A map source as read.
struct MapSource {
  std::string kind;          ///< "dataset" or "run"
  RenderInput input;         ///< what to draw, world frame
  int scans_total = 0;       ///< dataset: scans in the folder; run: keyframe clouds found
  int scans_used = 0;        ///< dataset: scans merged into the map; run: keyframe clouds merged
  std::size_t points = 0;    ///< map points after the voxel filter
};

/// Reads @p dir as a dataset folder (has poses_tum.txt and scans/) or a run folder (has estimate_tum.txt).
/// Throws MapSourceError naming the folder or file and what is wrong.
MapSource load_map_source(const std::filesystem::path& dir, const MapSourceOptions& options = {});

/// Reads a TUM trajectory file ("t tx ty tz qx qy qz qw" per line, t in seconds; '#' comments and blank lines
/// skipped); stamps are read exactly to the nanosecond. Throws MapSourceError naming the file and line.
std::vector<StampedPose> read_tum(const std::filesystem::path& file);

/// The organised scan @p file's returns (x y z) in the sensor frame, without NaN and zero points. Throws
/// MapSourceError naming the file.
std::vector<Vec3d> read_pcd_points(const std::filesystem::path& file, Iso3d* T_viewpoint = nullptr);

}  // namespace kf::reports
