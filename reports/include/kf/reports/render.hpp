#pragma once
/// @file render.hpp
/// Off-screen map snapshots with OSMesa (Mesa's software rasteriser, no display): world-frame points coloured by
/// height, keyframes as small axes, ground truth and estimated trajectories as lines, seen from the top
/// (orthographic) or from an oblique viewpoint (perspective). The same input and options give the same image, and
/// encode_png gives the same bytes (no time chunk, fixed compression settings).
///
/// Mesa driver: softpipe (plain C) unless GALLIUM_DRIVER is set; llvmpipe compiles code for the CPU at hand.
/// Colours: points by height with the viridis colour map (dark purple low, yellow high, over the 1st..99th
/// percentile of the points' z); ground truth black; estimate orange; keyframe axes x red, y green, z blue.
/// Trajectories and axes are drawn over the points (never hidden by trees or walls above them).

#include <array>
#include <cstdint>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "kf/core/geometry.hpp"

namespace kf::reports {

/// A rendering problem (OSMesa cannot create a context, bad options, PNG encoding); the message says which.
class RenderError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// An 8-bit RGB image, rows top to bottom, pixels left to right, 3 bytes per pixel.
struct Image {
  int width = 0;                  ///< [px]
  int height = 0;                 ///< [px]
  std::vector<std::uint8_t> rgb;  ///< width * height * 3 bytes

  /// The colour of pixel (column @p x, row @p y from the top).
  std::array<std::uint8_t, 3> at(int x, int y) const {
    const std::size_t i = (static_cast<std::size_t>(y) * width + x) * 3;
    return {rgb[i], rgb[i + 1], rgb[i + 2]};
  }
};

/// What to draw; every position is in the world frame [m].
struct RenderInput {
  std::vector<Vec3d> points_world;             ///< the map, coloured by height
  std::vector<Iso3d> keyframes_T_world_sensor;  ///< drawn as small axes
  std::vector<Vec3d> ground_truth;             ///< trajectory positions, drawn as a black line
  std::vector<Vec3d> estimate;                 ///< trajectory positions, drawn as an orange line
};

/// How to draw it.
struct RenderOptions {
  int width = 1024;        ///< image width [px]
  int height = 768;        ///< image height [px]
  std::string view = "top";  ///< "top" (orthographic, looking down -z, world x right, y up) or "oblique"
  /// the world box to frame; when min > max in any axis (the default) the box around the content is used (the
  /// points' 0.5th..99.5th percentile per axis, every trajectory pose and keyframe), grown by margin on each side
  Vec3d bounds_min{1, 1, 1};   ///< [m]
  Vec3d bounds_max{-1, -1, -1};  ///< [m]
  double margin = 0.03;        ///< share of the automatic box's size added on each side
  double azimuth_deg = -120.0;   ///< oblique: direction from the box centre to the camera, from +x toward +y [deg]
  double elevation_deg = 35.0;   ///< oblique: camera height angle above the xy plane [deg]
  double fov_deg = 40.0;         ///< oblique: vertical field of view [deg]
  double point_size_px = 2.0;    ///< point diameter [px], at least
  /// point diameter in the world [m] (e.g. the map's voxel size, so a voxel-filtered surface shows no gaps):
  /// converted with the camera's scale at its target (Camera::px_per_m); 0 = point_size_px only
  double point_size_m = 0.0;
  double line_width_px = 2.0;    ///< trajectory line width [px]
  double axis_length_m = 0.0;    ///< keyframe axis length [m]; 0 = 1 % of the box's horizontal diagonal
  std::array<std::uint8_t, 3> background{255, 255, 255};  ///< RGB

  template <class V> void fields(V& v) {
    v.num("width", width, 16, 8192, "px");
    v.num("height", height, 16, 8192, "px");
    v.choice("view", view, {"top", "oblique"});
    v.vec3("bounds_min", bounds_min, "m");
    v.vec3("bounds_max", bounds_max, "m");
    v.num("margin", margin, 0.0, 1.0, "");
    v.num("azimuth", azimuth_deg, -360.0, 360.0, "deg");
    v.num("elevation", elevation_deg, 1.0, 90.0, "deg");
    v.num("fov", fov_deg, 5.0, 120.0, "deg");
    v.num("point_size", point_size_px, 1.0, 64.0, "px");
    v.num("point_size_world", point_size_m, 0.0, 100.0, "m");
    v.num("line_width", line_width_px, 1.0, 64.0, "px");
    v.num("axis_length", axis_length_m, 0.0, 1000.0, "m");
  }
};

/// The camera a render uses: OpenGL view and projection matrices, and the pixel a world point lands on.
struct Camera {
  Eigen::Matrix4d T_eye_world = Eigen::Matrix4d::Identity();  ///< world -> eye (OpenGL eye frame, looking -z)
  Eigen::Matrix4d projection = Eigen::Matrix4d::Identity();   ///< eye -> clip
  int width = 0, height = 0;                                  ///< [px]
  double px_per_m = 0.0;  ///< image scale: exact for the top view, at the look-at point for the oblique one

  /// Pixel coordinates of @p p_world: x from the left edge, y from the top edge [px]; pixel (i, j) covers
  /// [i, i+1) x [j, j+1). Points behind the camera give NaN.
  Vec2d project(const Vec3d& p_world) const;
};

/// The camera for @p input under @p options. Top view: the box's xy extent is fitted into the image with one
/// scale for both axes (metres per pixel) and centred. Oblique: the camera looks at the box centre from
/// azimuth / elevation, at the nearest distance where all content (with explicit bounds: the whole box) is in
/// view. Throws RenderError for bad options.
Camera make_camera(const RenderInput& input, const RenderOptions& options);

/// Renders @p input off-screen with OSMesa. Throws RenderError (bad options, no OSMesa context).
Image render_map(const RenderInput& input, const RenderOptions& options);

/// The text every PNG kfsim writes carries in a tEXt chunk near its start ("Software"); an existing file is
/// replaced (with --force) only if it has it.
inline constexpr const char* kPngMarker = "kfsim render";

/// PNG bytes of @p image: 8-bit RGB, no time chunk, fixed zlib settings, a "Software: kfsim render" text chunk.
/// Throws RenderError.
std::string encode_png(const Image& image);

/// Writes @p image as PNG to @p file with checked writes (io::write_file). For a file that must never be left
/// half-written on its own, stage it (io::StagedOutput); inside a staged run folder this is enough.
/// Throws io::OutputError or RenderError.
void write_png(const std::filesystem::path& file, const Image& image);

/// Reads a PNG written by any tool into 8-bit RGB (alpha dropped, palettes and grey expanded). Throws
/// RenderError naming the file.
Image read_png(const std::filesystem::path& file);

/// The viridis colour map at @p t in [0, 1] (clamped), as RGB bytes.
std::array<std::uint8_t, 3> viridis(double t);

}  // namespace kf::reports
