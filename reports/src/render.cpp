#include "kf/reports/render.hpp"

#include <GL/osmesa.h>
#include <GL/gl.h>
#include <png.h>

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <csetjmp>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <memory>

#include "kf/io/output.hpp"

namespace kf::reports {
namespace fs = std::filesystem;
namespace {

constexpr double kPi = 3.14159265358979323846;

// the colours of the overlays (see the header)
constexpr std::array<float, 3> kGroundTruthColor{0.0f, 0.0f, 0.0f};
constexpr std::array<float, 3> kEstimateColor{1.0f, 0.45f, 0.0f};
constexpr std::array<float, 3> kAxisColors[3] = {{0.85f, 0.0f, 0.0f}, {0.0f, 0.65f, 0.0f}, {0.0f, 0.0f, 0.9f}};

struct Box {
  Vec3d min, max;
  Vec3d size() const { return max - min; }
  Vec3d centre() const { return 0.5 * (min + max); }
};

bool explicit_bounds(const RenderOptions& o) { return (o.bounds_min.array() <= o.bounds_max.array()).all(); }

// the box to frame: explicit bounds, or the box around all content grown by the margin
Box framed_box(const RenderInput& in, const RenderOptions& o) {
  if (explicit_bounds(o)) return {o.bounds_min, o.bounds_max};
  Box b{Vec3d::Constant(std::numeric_limits<double>::infinity()),
        Vec3d::Constant(-std::numeric_limits<double>::infinity())};
  auto grow = [&](const Vec3d& p) {
    if (!p.allFinite()) return;
    b.min = b.min.cwiseMin(p);
    b.max = b.max.cwiseMax(p);
  };
  // the points' 0.5th..99.5th percentile per axis (a few far returns do not shrink the map), then every
  // trajectory pose and keyframe
  std::vector<double> axis[3];
  for (const Vec3d& p : in.points_world)
    if (p.allFinite())
      for (int k = 0; k < 3; ++k) axis[k].push_back(p[k]);
  if (!axis[0].empty()) {
    for (int k = 0; k < 3; ++k) {
      std::vector<double>& v = axis[k];
      const auto lo = static_cast<std::ptrdiff_t>(0.005 * static_cast<double>(v.size() - 1));
      const auto hi = static_cast<std::ptrdiff_t>(0.995 * static_cast<double>(v.size() - 1));
      std::nth_element(v.begin(), v.begin() + lo, v.end());
      b.min[k] = v[static_cast<std::size_t>(lo)];
      std::nth_element(v.begin(), v.begin() + hi, v.end());
      b.max[k] = v[static_cast<std::size_t>(hi)];
    }
  }
  for (const Vec3d& p : in.ground_truth) grow(p);
  for (const Vec3d& p : in.estimate) grow(p);
  for (const Iso3d& T : in.keyframes_T_world_sensor) grow(T.translation());
  if (!(b.min.array() <= b.max.array()).all()) return {Vec3d::Constant(-1.0), Vec3d::Constant(1.0)};  // nothing
  // a flat or single-point box still gets a size, then the margin
  const Vec3d size = b.size().cwiseMax(1e-3 * std::max(1.0, b.size().maxCoeff()));
  const Vec3d grow_by = o.margin * size;
  const Vec3d c = b.centre();
  return {c - 0.5 * size - grow_by, c + 0.5 * size + grow_by};
}

void check_options(const RenderOptions& o) {
  if (o.width < 16 || o.width > 8192 || o.height < 16 || o.height > 8192)
    throw RenderError("image size " + std::to_string(o.width) + "x" + std::to_string(o.height) +
                      " is outside 16..8192 px");
  if (o.view != "top" && o.view != "oblique")
    throw RenderError("view '" + o.view + "' is not one of top, oblique");
  if (!(o.point_size_px >= 1.0 && o.point_size_px <= 64.0) || !(o.line_width_px >= 1.0 && o.line_width_px <= 64.0))
    throw RenderError("point size and line width must be within 1..64 px");
  if (!(o.point_size_m >= 0.0 && o.point_size_m <= 100.0)) throw RenderError("point size must be within 0..100 m");
  if (!(o.fov_deg >= 5.0 && o.fov_deg <= 120.0)) throw RenderError("fov must be within 5..120 deg");
  if (!(o.elevation_deg >= 1.0 && o.elevation_deg <= 90.0)) throw RenderError("elevation must be within 1..90 deg");
}

Eigen::Matrix4d translation(const Vec3d& t) {
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m.block<3, 1>(0, 3) = t;
  return m;
}

// glOrtho and gluPerspective, as matrices
Eigen::Matrix4d ortho(double l, double r, double b, double t, double n, double f) {
  Eigen::Matrix4d m = Eigen::Matrix4d::Zero();
  m(0, 0) = 2.0 / (r - l);
  m(1, 1) = 2.0 / (t - b);
  m(2, 2) = -2.0 / (f - n);
  m(0, 3) = -(r + l) / (r - l);
  m(1, 3) = -(t + b) / (t - b);
  m(2, 3) = -(f + n) / (f - n);
  m(3, 3) = 1.0;
  return m;
}

Eigen::Matrix4d perspective(double fovy_rad, double aspect, double n, double f) {
  const double c = 1.0 / std::tan(0.5 * fovy_rad);
  Eigen::Matrix4d m = Eigen::Matrix4d::Zero();
  m(0, 0) = c / aspect;
  m(1, 1) = c;
  m(2, 2) = (f + n) / (n - f);
  m(2, 3) = 2.0 * f * n / (n - f);
  m(3, 2) = -1.0;
  return m;
}

// the 1st and 99th percentile of the points' heights: the colour map's range
std::pair<double, double> height_range(const std::vector<Vec3d>& points) {
  std::vector<double> z;
  z.reserve(points.size());
  for (const Vec3d& p : points)
    if (p.allFinite()) z.push_back(p.z());
  if (z.empty()) return {0.0, 1.0};
  auto pick = [&](double q) {
    const auto k = static_cast<std::ptrdiff_t>(q * static_cast<double>(z.size() - 1));
    std::nth_element(z.begin(), z.begin() + k, z.end());
    return z[static_cast<std::size_t>(k)];
  };
  const double lo = pick(0.01), hi = pick(0.99);
  return {lo, hi > lo ? hi : lo + 1.0};
}

/// One OSMesa context over a buffer of our own, destroyed on every path.
class OffscreenContext {
 public:
  OffscreenContext(int width, int height) : buffer_(static_cast<std::size_t>(width) * height * 4, 0) {
    // softpipe (plain C) unless the user chose a driver: llvmpipe compiles its rasteriser for the CPU at hand,
    // softpipe gives the same pixels on any x86-64 machine with the same Mesa
    ::setenv("GALLIUM_DRIVER", "softpipe", 0);
    ctx_ = OSMesaCreateContextExt(OSMESA_RGBA, 24, 0, 0, nullptr);
    if (ctx_ == nullptr) throw RenderError("OSMesa: cannot create an off-screen OpenGL context");
    if (!OSMesaMakeCurrent(ctx_, buffer_.data(), GL_UNSIGNED_BYTE, width, height)) {
      OSMesaDestroyContext(ctx_);
      throw RenderError("OSMesa: cannot bind a " + std::to_string(width) + "x" + std::to_string(height) +
                        " buffer");
    }
    OSMesaPixelStore(OSMESA_Y_UP, 0);  // row 0 of the buffer is the top row
  }
  ~OffscreenContext() { OSMesaDestroyContext(ctx_); }
  OffscreenContext(const OffscreenContext&) = delete;
  OffscreenContext& operator=(const OffscreenContext&) = delete;
  const std::vector<std::uint8_t>& rgba() const { return buffer_; }

 private:
  std::vector<std::uint8_t> buffer_;
  OSMesaContext ctx_ = nullptr;
};

void draw_strip(const std::vector<Vec3d>& line, const Vec3d& origin, const std::array<float, 3>& color) {
  if (line.size() < 2) return;
  glColor3f(color[0], color[1], color[2]);
  glBegin(GL_LINE_STRIP);
  for (const Vec3d& p : line) {
    const Vec3d q = p - origin;
    glVertex3d(q.x(), q.y(), q.z());
  }
  glEnd();
}

}  // namespace

Vec2d Camera::project(const Vec3d& p_world) const {
  const Eigen::Vector4d clip = projection * T_eye_world * p_world.homogeneous();
  if (!(clip.w() > 0.0)) return Vec2d::Constant(std::numeric_limits<double>::quiet_NaN());
  const double x_ndc = clip.x() / clip.w(), y_ndc = clip.y() / clip.w();
  return {0.5 * (x_ndc + 1.0) * width, 0.5 * (1.0 - y_ndc) * height};
}

namespace {

// the top view: one scale for both axes, the box's xy extent fitted and centred; the eye above the box looking down
Camera top_camera(const Box& box, const RenderOptions& options) {
  const Vec3d c = box.centre(), size = box.size();
  Camera cam;
  cam.width = options.width;
  cam.height = options.height;
  const double dx = std::max(size.x(), 1e-6), dy = std::max(size.y(), 1e-6);
  const double px_per_m = std::min(options.width / dx, options.height / dy);
  const double hw = 0.5 * options.width / px_per_m, hh = 0.5 * options.height / px_per_m;
  const double lift = 1.0 + 0.1 * size.z();
  cam.T_eye_world = translation(Vec3d(-c.x(), -c.y(), -(box.max.z() + lift)));
  cam.projection = ortho(-hw, hw, -hh, hh, 0.5 * lift, size.z() + 2.0 * lift);
  cam.px_per_m = px_per_m;
  return cam;
}

/// An oblique view's directions: toward the camera, forward (f), side (s) and up (u), and the half-angle tangents.
struct ViewAxes {
  Vec3d to_camera, f, s, u;
  double tan_v = 0.0, tan_h = 0.0;
};

ViewAxes view_axes(const RenderOptions& options) {
  const double az = options.azimuth_deg * kPi / 180.0, el = options.elevation_deg * kPi / 180.0;
  const double fovy = options.fov_deg * kPi / 180.0;
  const double aspect = static_cast<double>(options.width) / options.height;
  ViewAxes a;
  a.tan_v = std::tan(0.5 * fovy);
  a.tan_h = a.tan_v * aspect;
  a.to_camera = Vec3d(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
  a.f = -a.to_camera;
  const Vec3d up = std::abs(a.f.z()) > 0.999 ? Vec3d(std::cos(az + kPi), std::sin(az + kPi), 0.0) : Vec3d::UnitZ();
  a.s = a.f.cross(up).normalized();
  a.u = a.s.cross(a.f);
  return a;
}

// what to frame: the box's corners for explicit bounds, else the content (a fixed subsample of the points)
std::vector<Vec3d> framed_points(const RenderInput& input, const Box& box, bool fit_box) {
  std::vector<Vec3d> frame;
  if (fit_box) {
    for (int k = 0; k < 8; ++k)
      frame.emplace_back((k & 1) ? box.max.x() : box.min.x(), (k & 2) ? box.max.y() : box.min.y(),
                         (k & 4) ? box.max.z() : box.min.z());
    return frame;
  }
  const std::size_t step = std::max<std::size_t>(1, input.points_world.size() / 50000);
  const Eigen::AlignedBox3d inside(box.min, box.max);
  for (std::size_t i = 0; i < input.points_world.size(); i += step)
    if (inside.contains(input.points_world[i])) frame.push_back(input.points_world[i]);
  frame.insert(frame.end(), input.ground_truth.begin(), input.ground_truth.end());
  frame.insert(frame.end(), input.estimate.begin(), input.estimate.end());
  for (const Iso3d& T : input.keyframes_T_world_sensor) frame.push_back(T.translation());
  std::erase_if(frame, [](const Vec3d& p) { return !p.allFinite(); });
  return frame;
}

// the nearest distance from @p target at which every framed point is in view
double fit_distance(const std::vector<Vec3d>& frame, const Vec3d& target, const ViewAxes& a) {
  double d = 0.0;
  for (const Vec3d& p : frame) {
    const Vec3d o = p - target;
    const double toward = o.dot(a.to_camera);
    d = std::max({d, toward + std::abs(o.dot(a.s)) / a.tan_h, toward + std::abs(o.dot(a.u)) / a.tan_v});
  }
  return d;
}

// content: the target moved to the middle of the content's image, twice, then fitted again; @p dist updated
Vec3d centre_on_content(const std::vector<Vec3d>& frame, Vec3d target, const ViewAxes& a, double& dist) {
  for (int pass = 0; pass < 2 && !frame.empty(); ++pass) {
    const Vec3d eye = target + dist * a.to_camera;
    double x0 = 1e300, x1 = -1e300, y0 = 1e300, y1 = -1e300;
    for (const Vec3d& p : frame) {
      const Vec3d o = p - eye;
      const double depth = o.dot(a.f);
      if (!(depth > 1e-6 * dist)) continue;
      x0 = std::min(x0, o.dot(a.s) / depth), x1 = std::max(x1, o.dot(a.s) / depth);
      y0 = std::min(y0, o.dot(a.u) / depth), y1 = std::max(y1, o.dot(a.u) / depth);
    }
    if (x0 > x1) break;
    target += dist * (0.5 * (x0 + x1) * a.s + 0.5 * (y0 + y1) * a.u);
    dist = fit_distance(frame, target, a);
  }
  return target;
}

// the oblique view: look at the centre from azimuth / elevation, as near as the framed points allow
Camera oblique_camera(const RenderInput& input, const RenderOptions& options, const Box& box) {
  const Vec3d c = box.centre(), size = box.size();
  const ViewAxes a = view_axes(options);
  const bool fit_box = explicit_bounds(options);
  const std::vector<Vec3d> frame = framed_points(input, box, fit_box);
  Vec3d target = c;
  double dist = fit_distance(frame, target, a);
  if (!fit_box) {
    target = centre_on_content(frame, target, a, dist);
    dist *= 1.0 + 2.0 * options.margin;
  }
  const double radius = std::max(0.5 * size.norm(), 1e-3) + (target - c).norm();
  dist = std::max(dist, 0.1 * radius);  // degenerate content still gets a viewpoint
  const Vec3d eye = target + dist * a.to_camera;
  Camera cam;
  cam.width = options.width;
  cam.height = options.height;
  Eigen::Matrix4d R = Eigen::Matrix4d::Identity();
  R.block<1, 3>(0, 0) = a.s.transpose();
  R.block<1, 3>(1, 0) = a.u.transpose();
  R.block<1, 3>(2, 0) = -a.f.transpose();
  cam.T_eye_world = R * translation(-eye);
  cam.px_per_m = options.height / (2.0 * dist * a.tan_v);
  // depth range over the whole box (points nearer than 1 % of the distance are clipped)
  const double fovy = options.fov_deg * kPi / 180.0;
  const double aspect = static_cast<double>(options.width) / options.height;
  cam.projection = perspective(fovy, aspect, std::max(dist - 1.05 * radius, 0.01 * dist), dist + 1.05 * radius);
  return cam;
}

// the map's points, coloured by height, nearest wins
void draw_points(const RenderInput& input, const RenderOptions& options, const Camera& cam, const Vec3d& origin) {
  const auto [z_lo, z_hi] = height_range(input.points_world);
  std::vector<float> xyz, rgb;
  xyz.reserve(input.points_world.size() * 3);
  rgb.reserve(input.points_world.size() * 3);
  for (const Vec3d& p : input.points_world) {
    if (!p.allFinite()) continue;
    const Vec3d q = p - origin;
    const auto col = viridis((p.z() - z_lo) / (z_hi - z_lo));
    for (int k = 0; k < 3; ++k) {
      xyz.push_back(static_cast<float>(q[k]));
      rgb.push_back(col[static_cast<std::size_t>(k)] / 255.0f);
    }
  }
  glEnable(GL_DEPTH_TEST);
  glDepthFunc(GL_LESS);
  const double point_px = std::clamp(std::max(options.point_size_px, options.point_size_m * cam.px_per_m), 1.0, 64.0);
  glPointSize(static_cast<float>(std::ceil(point_px - 1e-9)));
  if (!xyz.empty()) {
    glEnableClientState(GL_VERTEX_ARRAY);
    glEnableClientState(GL_COLOR_ARRAY);
    glVertexPointer(3, GL_FLOAT, 0, xyz.data());
    glColorPointer(3, GL_FLOAT, 0, rgb.data());
    glDrawArrays(GL_POINTS, 0, static_cast<GLsizei>(xyz.size() / 3));
    glDisableClientState(GL_COLOR_ARRAY);
    glDisableClientState(GL_VERTEX_ARRAY);
  }
}

// overlays drawn over the map: keyframe axes, then ground truth, then the estimate on top
void draw_overlays(const RenderInput& input, const RenderOptions& options, const Box& box, const Vec3d& origin) {
  glDisable(GL_DEPTH_TEST);
  glLineWidth(static_cast<float>(std::max(1.0, options.line_width_px - 1.0)));
  const Vec3d size = box.size();
  const double axis = options.axis_length_m > 0.0 ? options.axis_length_m
                                                  : 0.01 * std::hypot(size.x(), size.y());
  glBegin(GL_LINES);
  for (const Iso3d& T : input.keyframes_T_world_sensor) {
    const Vec3d p = T.translation() - origin;
    for (int k = 0; k < 3; ++k) {
      const Vec3d q = p + axis * T.linear().col(k);
      glColor3f(kAxisColors[k][0], kAxisColors[k][1], kAxisColors[k][2]);
      glVertex3d(p.x(), p.y(), p.z());
      glVertex3d(q.x(), q.y(), q.z());
    }
  }
  glEnd();
  glLineWidth(static_cast<float>(options.line_width_px));
  draw_strip(input.ground_truth, origin, kGroundTruthColor);
  draw_strip(input.estimate, origin, kEstimateColor);
}

}  // namespace

Camera make_camera(const RenderInput& input, const RenderOptions& options) {
  check_options(options);
  const Box box = framed_box(input, options);
  return options.view == "top" ? top_camera(box, options) : oblique_camera(input, options, box);
}

Image render_map(const RenderInput& input, const RenderOptions& options) {
  const Camera cam = make_camera(input, options);
  const Box box = framed_box(input, options);
  // coordinates go to OpenGL relative to the box centre (floats keep millimetres over kilometres)
  const Vec3d origin = box.centre();
  const int w = options.width, h = options.height;
  OffscreenContext context(w, h);

  // fixed state: no dithering, smoothing, blending or lighting, so every pixel is exactly one colour
  glViewport(0, 0, w, h);
  for (GLenum cap : {GL_DITHER, GL_BLEND, GL_LIGHTING, GL_POINT_SMOOTH, GL_LINE_SMOOTH, GL_MULTISAMPLE})
    glDisable(cap);
  glShadeModel(GL_FLAT);
  glClearColor(options.background[0] / 255.0f, options.background[1] / 255.0f, options.background[2] / 255.0f,
               1.0f);
  glClearDepth(1.0);
  glClear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT);
  glMatrixMode(GL_PROJECTION);
  glLoadMatrixd(cam.projection.data());
  glMatrixMode(GL_MODELVIEW);
  const Eigen::Matrix4d modelview = cam.T_eye_world * translation(origin);
  glLoadMatrixd(modelview.data());

  draw_points(input, options, cam, origin);
  draw_overlays(input, options, box, origin);
  glFinish();
  if (const GLenum err = glGetError(); err != GL_NO_ERROR)
    throw RenderError("OpenGL error " + std::to_string(err) + " while rendering");

  // RGBA -> RGB
  Image image{w, h, std::vector<std::uint8_t>(static_cast<std::size_t>(w) * h * 3)};
  const auto& rgba = context.rgba();
  for (std::size_t i = 0, n = static_cast<std::size_t>(w) * h; i < n; ++i)
    for (std::size_t k = 0; k < 3; ++k) image.rgb[i * 3 + k] = rgba[i * 4 + k];
  return image;
}

std::array<std::uint8_t, 3> viridis(double t) {
  // viridis sampled at nine points (matplotlib's table), linear in between
  static constexpr std::uint8_t kTable[9][3] = {{68, 1, 84},    {71, 44, 122},  {59, 81, 139},
                                                {44, 113, 142}, {33, 144, 141}, {39, 173, 129},
                                                {92, 200, 99},  {170, 220, 50}, {253, 231, 37}};
  if (!(t > 0.0)) t = 0.0;  // NaN too
  if (t > 1.0) t = 1.0;
  const double x = t * 8.0;
  const int i = std::min(static_cast<int>(x), 7);
  const double f = x - i;
  std::array<std::uint8_t, 3> out{};
  for (int k = 0; k < 3; ++k)
    out[static_cast<std::size_t>(k)] =
        static_cast<std::uint8_t>(std::lround((1.0 - f) * kTable[i][k] + f * kTable[i + 1][k]));
  return out;
}

namespace {

void append_to_string(png_structp png, png_bytep data, png_size_t length) {
  static_cast<std::string*>(png_get_io_ptr(png))->append(reinterpret_cast<const char*>(data), length);
}
void flush_nothing(png_structp) {}

// libpng's errors end in longjmp; the message is kept for the exception thrown after it
void on_png_error(png_structp png, png_const_charp message) {
  auto* text = static_cast<std::string*>(png_get_error_ptr(png));
  *text = message;
  png_longjmp(png, 1);
}
void on_png_warning(png_structp, png_const_charp) {}

}  // namespace

std::string encode_png(const Image& image) {
  if (image.width <= 0 || image.height <= 0 ||
      image.rgb.size() != static_cast<std::size_t>(image.width) * image.height * 3)
    throw RenderError("encode_png: image is " + std::to_string(image.width) + "x" + std::to_string(image.height) +
                      " with " + std::to_string(image.rgb.size()) + " bytes");
  std::string out, error;
  png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, &error, on_png_error, on_png_warning);
  png_infop info = png ? png_create_info_struct(png) : nullptr;
  if (info == nullptr) {
    png_destroy_write_struct(&png, nullptr);
    throw RenderError("encode_png: libpng cannot start");
  }
  std::vector<png_bytep> rows(static_cast<std::size_t>(image.height));
  for (int y = 0; y < image.height; ++y)
    rows[static_cast<std::size_t>(y)] =
        const_cast<png_bytep>(image.rgb.data()) + static_cast<std::size_t>(y) * image.width * 3;
  char key[] = "Software";
  char text[] = "kfsim render";
  png_text chunk{};
  chunk.compression = PNG_TEXT_COMPRESSION_NONE;
  chunk.key = key;
  chunk.text = text;
  if (setjmp(png_jmpbuf(png))) {
    png_destroy_write_struct(&png, &info);
    throw RenderError("encode_png: " + error);
  }
  // fixed settings and no tIME chunk: the same image always gives the same bytes
  png_set_write_fn(png, &out, append_to_string, flush_nothing);
  png_set_IHDR(png, info, static_cast<png_uint_32>(image.width), static_cast<png_uint_32>(image.height), 8,
               PNG_COLOR_TYPE_RGB, PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
  png_set_compression_level(png, 9);
  png_set_text(png, info, &chunk, 1);
  png_write_info(png, info);
  png_write_image(png, rows.data());
  png_write_end(png, nullptr);
  png_destroy_write_struct(&png, &info);
  return out;
}

void write_png(const fs::path& file, const Image& image) { io::write_file(file, encode_png(image)); }

Image read_png(const fs::path& file) {
  png_image img{};
  img.version = PNG_IMAGE_VERSION;
  if (!png_image_begin_read_from_file(&img, file.c_str()))
    throw RenderError(file.string() + ": not a readable PNG (" + img.message + ")");
  img.format = PNG_FORMAT_RGB;
  Image out{static_cast<int>(img.width), static_cast<int>(img.height),
            std::vector<std::uint8_t>(PNG_IMAGE_SIZE(img))};
  if (!png_image_finish_read(&img, nullptr, out.rgb.data(), 0, nullptr)) {
    const std::string message = img.message;
    png_image_free(&img);
    throw RenderError(file.string() + ": cannot decode PNG (" + message + ")");
  }
  return out;
}

}  // namespace kf::reports
