#pragma once
/// @file scan_folder.hpp
/// Reading recorded or simulated scans without the simulator: a folder of PCD scans (a `kfsim simulate` dataset
/// keeps them in DIR/scans/NNNNNN.pcd, see kf/sim/dataset.hpp; any folder of *.pcd files works), TUM pose files
/// (T_world_sensor per scan) and PCD writing for merged maps. Frames follow kf/core/geometry.hpp: scan points are
/// in the sensor frame, T_world_sensor maps them into the world frame. Errors throw InputError naming the file
/// (and the line, for text files).

#include <cstdint>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <vector>

#include "kf/core/geometry.hpp"

namespace kf::io {

/// An input that cannot be read or does not hold what it must; the message names the file.
class InputError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// The scans of @p dir: DIR/scans/*.pcd if that folder exists, else DIR/*.pcd, sorted by file name (NNNNNN.pcd
/// sorts in scan order). Empty when there are none. Throws InputError if @p dir is not a folder.
std::vector<std::filesystem::path> list_scans(const std::filesystem::path& dir);

/// The points of one PCD file (any encoding PCL reads: ascii, binary, binary_compressed; fields x y z as float32
/// or float64) [m], in the file's frame; points with a non-finite coordinate, or exactly (0, 0, 0) (no return in
/// Ouster's staggered layout), are skipped. Throws InputError naming the file when it cannot be read or has no
/// x y z fields.
std::vector<Vec3d> read_pcd_points(const std::filesystem::path& file);

/// Bytes a scan adds to a map: 12 B (x y z as float32) per valid point. The byte budget of `kfsim summarize`
/// and the bytes stored in descriptors.bin count scans this way.
inline std::uint64_t scan_bytes(std::size_t valid_points) { return 12 * static_cast<std::uint64_t>(valid_points); }

/// Reads a TUM trajectory: one pose per line "t tx ty tz qx qy qz qw" (t in seconds, quaternion normalised on
/// reading), '#' comments and blank lines skipped. Throws InputError naming the file and line for a line that
/// does not hold 8 finite numbers, a zero quaternion, or time stamps that go backwards.
std::vector<StampedPose> read_tum(const std::filesystem::path& file);

/// A binary PCD (v0.7, fields x y z float32, unorganised) of @p points, as bytes to write with write_file.
std::string pcd_xyz_bytes(const std::vector<Vec3d>& points);

}  // namespace kf::io
