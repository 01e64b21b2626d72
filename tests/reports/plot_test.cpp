// Report figures through gnuplot: a valid, non-trivial PNG for each kind of figure, the same bytes for the same
// data, a clear error when gnuplot is missing or the input is inconsistent, and no file left behind on failure.
#include <gtest/gtest.h>

#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "kf/reports/plot.hpp"
#include "kf/reports/render.hpp"

namespace fs = std::filesystem;
using namespace kf::reports;

namespace {

std::string read_bytes(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

class PlotTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("plot_test_" + std::to_string(::getpid()));
    fs::create_directories(dir_);
  }
  void TearDown() override {
    // for a person to look at: KF_TEST_IMAGES=folder keeps the figures
    if (const char* keep = std::getenv("KF_TEST_IMAGES"))
      for (const auto& e : fs::directory_iterator(dir_))
        fs::copy_file(e.path(), fs::path(keep) / e.path().filename(), fs::copy_options::overwrite_existing);
    fs::remove_all(dir_);
  }

  /// Checks @p file is a PNG of @p w x @p h px that is not one flat colour.
  void expect_figure(const fs::path& file, int w, int h) {
    const std::string bytes = read_bytes(file);
    ASSERT_GT(bytes.size(), 8u) << file;
    EXPECT_EQ(bytes.substr(0, 8), std::string("\x89PNG\r\n\x1a\n", 8));
    EXPECT_GT(bytes.size(), 5000u) << "a figure with axes, text and lines compresses to more than this";
    const Image img = read_png(file);
    EXPECT_EQ(img.width, w);
    EXPECT_EQ(img.height, h);
    std::size_t non_white = 0;
    for (std::size_t i = 0; i + 2 < img.rgb.size(); i += 3)
      non_white += img.rgb[i] < 250 || img.rgb[i + 1] < 250 || img.rgb[i + 2] < 250;
    const double share = static_cast<double>(non_white) / (static_cast<double>(w) * h);
    EXPECT_GT(share, 0.01) << "lines and text cover some of the figure";
    EXPECT_LT(share, 0.9) << "but the background shows";
  }

  // two strategies over 100 scans, one with a gap (no data) and a degenerate stretch
  static Panel time_panel() {
    Panel p;
    p.title = "time per scan";
    p.xlabel = "scan";
    p.ylabel = "time [ms]";
    Series a{"greedy_strategy", {}, {}, ""}, b{"every-5m", {}, {}, ""};
    for (int i = 0; i < 100; ++i) {
      a.x.push_back(i);
      a.y.push_back(i >= 40 && i < 45 ? NAN : 20 + 5 * std::sin(0.2 * i));
      b.x.push_back(i);
      b.y.push_back(15 + 0.1 * i);
    }
    p.series = {a, b};
    p.shaded = {{30, 50}, {80, 85}};
    return p;
  }

  fs::path dir_;
};

}  // namespace

TEST_F(PlotTest, LinePlotIsAValidFigureAndDeterministic) {
  plot_lines(dir_ / "lines.png", time_panel(), {.width = 640, .height = 360, .title = "t"});
  expect_figure(dir_ / "lines.png", 640, 360);
  plot_lines(dir_ / "lines_again.png", time_panel(), {.width = 640, .height = 360, .title = "t"});
  EXPECT_EQ(read_bytes(dir_ / "lines.png"), read_bytes(dir_ / "lines_again.png"));
  EXPECT_EQ(read_bytes(dir_ / "lines.png").find("tIME"), std::string::npos);
}

TEST_F(PlotTest, ShadedIntervalsAreDrawn) {
  // the shaded band's colour appears only with the intervals
  Panel p = time_panel();
  plot_lines(dir_ / "shaded.png", p, {.width = 640, .height = 360});
  p.shaded.clear();
  plot_lines(dir_ / "plain.png", p, {.width = 640, .height = 360});
  auto band_pixels = [](const Image& img) {
    int n = 0;
    for (std::size_t i = 0; i + 2 < img.rgb.size(); i += 3)
      n += img.rgb[i] == 0xf2 && img.rgb[i + 1] == 0xd0 && img.rgb[i + 2] == 0xd0;
    return n;
  };
  EXPECT_GT(band_pixels(read_png(dir_ / "shaded.png")), 1000);
  EXPECT_EQ(band_pixels(read_png(dir_ / "plain.png")), 0);
}

TEST_F(PlotTest, PanelsAndTopViewAreValidFigures) {
  Panel kf = time_panel(), lam = time_panel(), t = time_panel();
  kf.title = "keyframes per submap";
  kf.ylabel = "keyframes";
  kf.xlabel = "";
  lam.title = "lambda_min";
  lam.log_y = true;
  lam.xlabel = "";
  plot_panels(dir_ / "panels.png", {kf, lam, t}, {.width = 800, .height = 900, .title = "submaps over the run"});
  expect_figure(dir_ / "panels.png", 800, 900);

  Panel xy;
  xy.title = "trajectory (top view)";
  xy.xlabel = "x [m]";
  xy.ylabel = "y [m]";
  Series gt{"ground truth", {}, {}, "#000000"}, est{"estimate", {}, {}, ""};
  for (int i = 0; i <= 100; ++i) {
    const double a = 2 * M_PI * i / 100;
    gt.x.push_back(30 * std::cos(a));
    gt.y.push_back(15 * std::sin(a));
    est.x.push_back(30.5 * std::cos(a) + 0.01 * i);
    est.y.push_back(15.3 * std::sin(a));
  }
  xy.series = {gt, est};
  plot_xy(dir_ / "xy.png", xy, {.width = 600, .height = 400});
  expect_figure(dir_ / "xy.png", 600, 400);
}

TEST_F(PlotTest, EmptyDataGivesANoDataFigure) {
  Panel p;
  p.title = "nothing measured";
  p.series = {Series{"all null", {0, 1, 2}, {NAN, NAN, NAN}, ""}};
  plot_lines(dir_ / "empty.png", p, {.width = 320, .height = 240});
  EXPECT_EQ(read_png(dir_ / "empty.png").width, 320);
  // on a log axis too (gnuplot refuses the no-data frame [0:1] there), alone and as a row of panels
  p.log_y = true;
  plot_lines(dir_ / "empty_log.png", p, {.width = 320, .height = 240});
  EXPECT_EQ(read_png(dir_ / "empty_log.png").width, 320);
  Panel no_series;
  no_series.log_y = true;
  plot_panels(dir_ / "empty_panels.png", {p, no_series}, {.width = 320, .height = 480});
  EXPECT_EQ(read_png(dir_ / "empty_panels.png").height, 480);
  // the temporary gnuplot folder went beside the figure, and went away
  for (const auto& e : fs::directory_iterator(dir_))
    EXPECT_EQ(e.path().filename().string().rfind(".kfsim-plot-", 0), std::string::npos) << e.path();
}

TEST_F(PlotTest, MissingGnuplotAndBadInputFailClearlyAndWriteNothing) {
  PlotOptions o;
  o.gnuplot = "/nonexistent/gnuplot";
  try {
    plot_lines(dir_ / "a.png", time_panel(), o);
    FAIL() << "expected PlotError";
  } catch (const PlotError& e) {
    EXPECT_NE(std::string(e.what()).find("gnuplot-nox"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(fs::exists(dir_ / "a.png"));

  Panel bad = time_panel();
  bad.series[0].y.pop_back();
  EXPECT_THROW(plot_lines(dir_ / "b.png", bad), PlotError);
  bad = time_panel();
  bad.series[1].color = "red";
  EXPECT_THROW(plot_lines(dir_ / "b.png", bad), PlotError);
  EXPECT_FALSE(fs::exists(dir_ / "b.png"));
  EXPECT_THROW(plot_panels(dir_ / "c.png", {}), PlotError);
}
