// Off-screen snapshots: known points land on the pixels the camera model says, overlays are drawn in their
// colours, and the same input gives the same PNG bytes.
#include <gtest/gtest.h>

#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>

#include "kf/reports/render.hpp"

namespace fs = std::filesystem;
using namespace kf;
using namespace kf::reports;

namespace {

using Rgb = std::array<std::uint8_t, 3>;
constexpr Rgb kWhite{255, 255, 255};

// a 100 x 100 image over the box [0, 10] m x [0, 10] m: 10 px per metre, x right, y up
RenderOptions top_10m() {
  RenderOptions o;
  o.width = 100;
  o.height = 100;
  o.view = "top";
  o.bounds_min = Vec3d(0, 0, 0);
  o.bounds_max = Vec3d(10, 10, 1);
  o.point_size_px = 1;
  o.line_width_px = 1;
  return o;
}

int non_background(const Image& img, const Rgb& bg = kWhite) {
  int n = 0;
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < img.width; ++x) n += img.at(x, y) != bg;
  return n;
}

// a deterministic "terrain" of points: a 200 x 200 grid over 40 m with a height wave
std::vector<Vec3d> wave_cloud() {
  std::vector<Vec3d> pts;
  for (int i = 0; i < 200; ++i)
    for (int j = 0; j < 200; ++j) {
      const double x = i * 0.2, y = j * 0.2;
      pts.emplace_back(x, y, 2.0 * std::sin(0.3 * x) * std::cos(0.2 * y));
    }
  return pts;
}

}  // namespace

TEST(Render, TopViewPutsKnownPointsAtExpectedPixels) {
  // five points on the ground and one 1 m up, each at a pixel centre of the analytic mapping
  // column = 10 x, row = 10 (10 - y)
  RenderInput in;
  const std::vector<std::pair<int, int>> ground_px = {{20, 29}, {0, 0}, {99, 99}, {73, 5}, {50, 50}};
  for (const auto& [c, r] : ground_px) in.points_world.emplace_back((c + 0.5) / 10.0, 10.0 - (r + 0.5) / 10.0, 0.0);
  in.points_world.emplace_back(3.15, 1.15, 1.0);  // column 31, row 88
  const Image img = render_map(in, top_10m());
  ASSERT_EQ(img.width, 100);
  ASSERT_EQ(img.height, 100);
  // heights 0 and 1 are the ends of the colour map: viridis(0) and viridis(1)
  for (const auto& [c, r] : ground_px) EXPECT_EQ(img.at(c, r), viridis(0.0)) << "pixel " << c << "," << r;
  EXPECT_EQ(img.at(31, 88), viridis(1.0));
  EXPECT_EQ(non_background(img), 6) << "a 1 px point covers exactly one pixel";
  EXPECT_EQ(img.at(21, 29), kWhite);
  EXPECT_EQ(img.at(20, 30), kWhite);

  // the camera model says the same
  const Camera cam = make_camera(in, top_10m());
  const Vec2d px = cam.project(Vec3d(2.05, 7.05, 0.0));
  EXPECT_NEAR(px.x(), 20.5, 1e-9);
  EXPECT_NEAR(px.y(), 29.5, 1e-9);
}

TEST(Render, OverlaysAreDrawnInTheirColoursOverThePoints) {
  RenderInput in;
  // a dense ground patch under the lines, and a tree top above them
  for (int i = 0; i < 100; ++i)
    for (int j = 0; j < 100; ++j) in.points_world.emplace_back((i + 0.5) / 10.0, (j + 0.5) / 10.0, 0.0);
  in.points_world.emplace_back(5.55, 2.05, 1.0);
  in.ground_truth = {Vec3d(1.0, 2.05, 0.5), Vec3d(9.0, 2.05, 0.5)};  // row 79, columns 10..90
  in.estimate = {Vec3d(1.0, 8.05, 0.5), Vec3d(9.0, 8.05, 0.5)};      // row 19
  in.keyframes_T_world_sensor.push_back(Iso3d(Eigen::Translation3d(5.05, 5.05, 0.5)));
  RenderOptions o = top_10m();
  o.axis_length_m = 2.0;
  const Image img = render_map(in, o);

  // ground truth black, drawn over the tree top at column 55
  EXPECT_EQ(img.at(30, 79), (Rgb{0, 0, 0}));
  EXPECT_EQ(img.at(55, 79), (Rgb{0, 0, 0}));
  // estimate orange
  const Rgb est = img.at(40, 19);
  EXPECT_EQ(est[0], 255);
  EXPECT_NEAR(est[1], 115, 1);
  EXPECT_EQ(est[2], 0);
  // keyframe axes: x (red) to the right, y (green) up the image
  const Rgb ax = img.at(60, 49), ay = img.at(50, 40);
  EXPECT_GT(ax[0], 200);
  EXPECT_LT(ax[1], 10);
  EXPECT_LT(ay[0], 10);
  EXPECT_GT(ay[1], 150);
  // everything else is ground, at height 0
  EXPECT_EQ(img.at(5, 5), viridis(0.0));
}

TEST(Render, SameInputGivesSamePngBytes) {
  RenderInput in;
  in.points_world = wave_cloud();
  for (int k = 0; k < 20; ++k) {
    const double a = 0.3 * k;
    in.ground_truth.emplace_back(20 + 10 * std::cos(a), 20 + 10 * std::sin(a), 1.0);
    in.estimate.emplace_back(20.3 + 10 * std::cos(a), 20 + 10.2 * std::sin(a), 1.0);
    if (k % 5 == 0) {
      Iso3d T = Iso3d::Identity();
      T.translation() = in.ground_truth.back();
      T.linear() = Eigen::AngleAxisd(a, Vec3d::UnitZ()).toRotationMatrix();
      in.keyframes_T_world_sensor.push_back(T);
    }
  }
  for (const char* view : {"top", "oblique"}) {
    RenderOptions o;
    o.width = 320;
    o.height = 240;
    o.view = view;
    const std::string a = encode_png(render_map(in, o));
    const std::string b = encode_png(render_map(in, o));
    EXPECT_EQ(a, b) << view;
    ASSERT_GT(a.size(), 8u);
    EXPECT_EQ(a.substr(0, 8), std::string("\x89PNG\r\n\x1a\n", 8));
    EXPECT_NE(a.substr(0, 512).find(kPngMarker), std::string::npos) << "marker within the first 512 bytes";
    EXPECT_EQ(a.find("tIME"), std::string::npos);
  }
}

TEST(Render, MapCoversTheImageAndViewsDiffer) {
  RenderInput in;
  in.points_world = wave_cloud();
  RenderOptions o;
  o.width = 200;
  o.height = 150;
  const Image top = render_map(in, o);
  o.view = "oblique";
  const Image oblique = render_map(in, o);
  // the square cloud fills the middle of a 4:3 image from the top: most of its 150 x 150 px
  EXPECT_GT(non_background(top), 150 * 150 * 8 / 10);
  EXPECT_GT(non_background(oblique), 200 * 150 / 5);
  EXPECT_NE(top.rgb, oblique.rgb);
  if (const char* dir = std::getenv("KF_TEST_IMAGES")) {  // for a person to look at
    write_png(fs::path(dir) / "render_test_top.png", top);
    write_png(fs::path(dir) / "render_test_oblique.png", oblique);
  }
  // explicit bounds: the box centre is at the image centre, the whole box in view, in both views
  o.bounds_min = Vec3d(0, 0, -2);
  o.bounds_max = Vec3d(40, 40, 2);
  for (const char* view : {"top", "oblique"}) {
    o.view = view;
    const Camera cam = make_camera(in, o);
    const Vec2d c = cam.project(Vec3d(20, 20, 0));
    EXPECT_NEAR(c.x(), 100.0, 1e-6) << view;
    EXPECT_NEAR(c.y(), 75.0, 1e-6) << view;
    for (int k = 0; k < 8; ++k) {
      const Vec2d px = cam.project(Vec3d(k & 1 ? 40 : 0, k & 2 ? 40 : 0, k & 4 ? 2 : -2));
      EXPECT_TRUE(px.x() >= -1e-6 && px.x() <= 200 + 1e-6 && px.y() >= -1e-6 && px.y() <= 150 + 1e-6)
          << view << " corner " << k << " at " << px.transpose();
    }
  }
}

TEST(Render, PngRoundTripsAndBadOptionsThrow) {
  RenderInput in;
  in.points_world = wave_cloud();
  RenderOptions o;
  o.width = 64;
  o.height = 48;
  const Image img = render_map(in, o);
  const fs::path file = fs::temp_directory_path() / ("render_test_" + std::to_string(::getpid()) + ".png");
  write_png(file, img);
  const Image back = read_png(file);
  fs::remove(file);
  EXPECT_EQ(back.width, 64);
  EXPECT_EQ(back.height, 48);
  EXPECT_EQ(back.rgb, img.rgb);

  o.view = "side";
  EXPECT_THROW(render_map(in, o), RenderError);
  o.view = "top";
  o.width = 4;
  EXPECT_THROW(render_map(in, o), RenderError);
  EXPECT_THROW(read_png("/nonexistent/file.png"), RenderError);
}
