// The learned descriptor (kf/core/learned_descriptor.hpp): range image geometry, yaw invariance by construction,
// unit norm, determinism, weights round trip and bad weights files. Weights come from a freshly initialised
// trainer saved to a temporary folder (the shipped weights are graded in tests/sim/learned_descriptor_slow_test).
#include "kf/core/learned_descriptor.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <thread>

#include <unistd.h>

#include "kf/core/random.hpp"

using namespace kf;
namespace fs = std::filesystem;

namespace {

// a scan whose every point sits at a pixel centre of @p g (so a rotation by whole columns moves no point across
// a pixel edge): range varies with row and column like a room with a few pillars
std::vector<Vec3d> pixel_centre_scan(const RangeImageGeometry& g, std::uint64_t seed) {
  std::vector<Vec3d> points;
  CounterRng rng(seed, stream_id("test_scan"));
  const double deg = M_PI / 180.0;
  for (int r = 0; r < g.rows; ++r)
    for (int c = 0; c < g.columns; ++c) {
      const double el = (g.elevation_max_deg - (r + 0.5) * (g.elevation_max_deg - g.elevation_min_deg) / g.rows) * deg;
      const double az = -M_PI + (c + 0.5) * 2.0 * M_PI / g.columns;
      const double range = 4.0 + 3.0 * std::sin(3.0 * az) + 2.0 * std::cos(el * 4.0) + (c % 17 == 0 ? -2.0 : 0.0) +
                           0.2 * rng.uniform();
      points.push_back(range * Vec3d(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el)));
    }
  return points;
}

std::vector<Vec3d> rotated(const std::vector<Vec3d>& points, double yaw) {
  const Eigen::AngleAxisd R(yaw, Vec3d::UnitZ());
  std::vector<Vec3d> out;
  for (const Vec3d& p : points) out.push_back(R * p);
  return out;
}

// this process's folder for weight files, removed when the process ends (ctest runs each test in its own
// process, so a folder left behind per process would pile up in /tmp)
const fs::path& weights_dir() {
  struct Dir {
    fs::path path = fs::temp_directory_path() / ("kf_learned_test_" + std::to_string(::getpid()));
    ~Dir() {
      std::error_code ec;
      fs::remove_all(path, ec);
    }
  };
  static const Dir dir;
  return dir.path;
}

// weights of an initialised (untrained) network for @p rows x @p columns, written once per size
std::string weights_for(int rows, int columns, std::uint64_t seed = 7) {
  const fs::path& dir = weights_dir();
  fs::create_directories(dir);
  const fs::path file = dir / ("w_" + std::to_string(rows) + "x" + std::to_string(columns) + "_" +
                               std::to_string(seed) + ".pt");
  if (!fs::exists(file)) {
    RangeImageGeometry g;
    g.rows = rows;
    g.columns = columns;
    LearnedTrainerOptions o;
    o.seed = seed;
    LearnedTrainer(LearnedNetConfig{}, g, o).save(file.string());
  }
  return file.string();
}

DescriptorConfig learned_config(const std::string& weights, int columns = 256) {
  DescriptorConfig c;
  c.type = "learned";
  c.weights = weights;
  c.columns = columns;
  return c;
}

// the message of the std::invalid_argument @p f throws ("" when it throws none)
template <class F> std::string invalid_argument_of(F f) {
  try {
    f();
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "";
}

}  // namespace

#define REQUIRE_TORCH()                                                          \
  if (!learned_descriptor_available()) GTEST_SKIP() << "built without libtorch"

TEST(RangeImage, PointsLandInTheirPixelWithTheNearestRange) {
  RangeImageGeometry g;  // 32 x 256 over [-45, 45] deg, ranges / 80 m
  // a point straight ahead (azimuth 0: column W/2) slightly above the horizon (row 15), and a nearer one behind it
  const double el = 1.0 * M_PI / 180.0;
  const std::vector<Vec3d> points = {10.0 * Vec3d(std::cos(el), 0.001, std::sin(el)),
                                     5.0 * Vec3d(std::cos(el), 0.001, std::sin(el)),
                                     Vec3d(0, 0, 0),                     // no return
                                     Vec3d(1.0, 0.0, 5.0)};              // 79 deg: outside the band
  const std::vector<float> image = range_image(points, g);
  ASSERT_EQ(image.size(), 32u * 256u);
  EXPECT_NEAR(image[15 * 256 + 128], 1.0 - 5.0 / 80.0, 1e-6);
  int filled = 0;
  for (float v : image) filled += v != 0.0f;
  EXPECT_EQ(filled, 1);
  // far points clamp to max_range: 0, as no return
  EXPECT_FLOAT_EQ(range_image(std::vector<Vec3d>{Vec3d(500, 1, 0)}, g)[16 * 256 + 128], 0.0f);
}

TEST(RangeImage, WholeColumnYawShiftsTheImageByColumns) {
  const RangeImageGeometry g;
  const std::vector<Vec3d> scan = pixel_centre_scan(g, 1);
  const std::vector<float> a = range_image(scan, g);
  const int k = 37;
  const std::vector<float> b = range_image(rotated(scan, k * 2.0 * M_PI / g.columns), g);
  for (int r = 0; r < g.rows; ++r)
    for (int c = 0; c < g.columns; ++c)
      ASSERT_EQ(a[r * g.columns + c], b[r * g.columns + (c + k) % g.columns]) << r << " " << c;
}

TEST(LearnedDescriptor, UnitNormDimensionAndName) {
  REQUIRE_TORCH();
  const auto phi = make_descriptor(learned_config(weights_for(32, 256)));
  EXPECT_STREQ(phi->name(), "learned");
  ASSERT_EQ(phi->dimension(), 256);
  for (std::uint64_t seed : {1, 2, 3}) {
    const std::vector<float> d = phi->compute(pixel_centre_scan(RangeImageGeometry{}, seed));
    ASSERT_EQ(d.size(), 256u);
    double norm = 0.0;
    for (float v : d) norm += double(v) * v;
    EXPECT_NEAR(std::sqrt(norm), 1.0, 1e-5);
  }
  // an empty scan still gives a unit vector
  const std::vector<float> empty = phi->compute(std::vector<Vec3d>{});
  double norm = 0.0;
  for (float v : empty) norm += double(v) * v;
  EXPECT_NEAR(std::sqrt(norm), 1.0, 1e-5);
}

TEST(LearnedDescriptor, YawInvariantByConstruction) {
  REQUIRE_TORCH();
  const auto phi = make_descriptor(learned_config(weights_for(32, 256)));
  const std::vector<Vec3d> scan = pixel_centre_scan(RangeImageGeometry{}, 1);
  const std::vector<float> d0 = phi->compute(scan);
  // whole columns: a permutation of the tokens, equal up to summation order
  for (int k : {1, 64, 129, 255}) {
    const std::vector<float> dk = phi->compute(rotated(scan, k * 2.0 * M_PI / 256));
    for (int i = 0; i < 256; ++i) ASSERT_NEAR(dk[i], d0[i], 1e-5) << "k " << k << " i " << i;
  }
  // arbitrary angles: points move between pixels; still far closer than another scan
  const double other = descriptor_distance(d0, phi->compute(pixel_centre_scan(RangeImageGeometry{}, 9)));
  const std::vector<Vec3d> dense = [&] {
    RangeImageGeometry fine;
    fine.columns = 2048;  // 8 points per column, as a real scan has
    return pixel_centre_scan(fine, 1);
  }();
  const std::vector<float> e0 = phi->compute(dense);
  for (double yaw_deg : {0.3, 17.0, 133.7, -91.1}) {
    const double d = descriptor_distance(e0, phi->compute(rotated(dense, yaw_deg * M_PI / 180.0)));
    EXPECT_LT(d, 0.02) << yaw_deg;
  }
  EXPECT_GT(other, 0.0);
}

TEST(LearnedDescriptor, DeterministicAcrossObjectsAndThreads) {
  REQUIRE_TORCH();
  const std::string w = weights_for(32, 256);
  const auto a = make_descriptor(learned_config(w));
  const auto b = make_descriptor(learned_config(w));
  const std::vector<Vec3d> scan = pixel_centre_scan(RangeImageGeometry{}, 4);
  const std::vector<float> da = a->compute(scan);
  EXPECT_EQ(da, b->compute(scan));
  EXPECT_EQ(da, a->compute(scan));
  // concurrent calls on one object give the same bits
  std::vector<float> t1, t2;
  std::thread x([&] { t1 = a->compute(scan); });
  std::thread y([&] { t2 = a->compute(scan); });
  x.join();
  y.join();
  EXPECT_EQ(t1, da);
  EXPECT_EQ(t2, da);
}

TEST(LearnedDescriptor, SaveLoadRoundTripAndTrainingIsReproducible) {
  REQUIRE_TORCH();
  RangeImageGeometry g;
  g.columns = 64;
  LearnedNetConfig net;
  net.conv1 = 4, net.conv2 = 8, net.conv3 = 8, net.conv4 = 8, net.d_model = 8, net.heads = 2, net.feedforward = 16;
  net.clusters = 4;
  // a toy problem: 6 scans, overlap falls with the index difference
  std::vector<std::vector<float>> images;
  std::vector<float> overlap(36);
  for (int i = 0; i < 6; ++i) {
    images.push_back(range_image(pixel_centre_scan(g, static_cast<std::uint64_t>(i / 2 + 1)), g));
    for (int j = 0; j < 6; ++j) overlap[i * 6 + j] = static_cast<float>(1.0 / (1.0 + std::abs(i - j)));
  }
  LearnedTrainerOptions o;
  o.seed = 3;
  LearnedTrainer t1(net, g, o), t2(net, g, o);
  double first = 0.0, last = 0.0;
  for (int s = 0; s < 30; ++s) {
    const LearnedStepLoss l1 = t1.step(images, overlap);
    const LearnedStepLoss l2 = t2.step(images, overlap);
    EXPECT_EQ(l1.total, l2.total) << "step " << s;  // same seed, same data: same bits
    EXPECT_GT(l1.triples, 0);
    if (s == 0) first = l1.total;
    last = l1.total;
  }
  EXPECT_LT(last, first);  // it learns the toy order
  // the saved file gives the trainer's own descriptors
  const fs::path file = fs::temp_directory_path() / ("kf_learned_roundtrip_" + std::to_string(::getpid()) + ".pt");
  t1.save(file.string());
  const LearnedDescriptor loaded(learned_config(file.string(), 64));
  EXPECT_EQ(loaded.net().d_model, 8);
  const auto embedded = t1.embed(images);
  for (std::size_t i = 0; i < images.size(); ++i) {
    const std::vector<float> d = loaded.compute_image(images[i]);
    for (std::size_t k = 0; k < d.size(); ++k) ASSERT_NEAR(d[k], embedded[i][k], 1e-6);
  }
  fs::remove(file);
}

TEST(LearnedDescriptor, BadWeightsAreErrorsNamingTheFileAndWhatWasExpected) {
  REQUIRE_TORCH();
  const fs::path dir = fs::temp_directory_path() / ("kf_learned_bad_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  // missing
  const std::string missing = (dir / "nope.pt").string();
  std::string what = invalid_argument_of([&] { make_descriptor(learned_config(missing)); });
  EXPECT_NE(what.find(missing), std::string::npos) << what;
  EXPECT_NE(what.find("no such file"), std::string::npos) << what;
  // corrupt: not an archive, and a truncated archive
  const std::string corrupt = (dir / "corrupt.pt").string();
  std::ofstream(corrupt) << "these are not weights";
  what = invalid_argument_of([&] { make_descriptor(learned_config(corrupt)); });
  EXPECT_NE(what.find(corrupt), std::string::npos) << what;
  EXPECT_NE(what.find("not a weights archive"), std::string::npos) << what;
  const std::string good = weights_for(32, 256);
  const std::string truncated = (dir / "truncated.pt").string();
  {
    std::ifstream in(good, std::ios::binary);
    std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    std::ofstream(truncated, std::ios::binary) << bytes.substr(0, bytes.size() / 2);
  }
  what = invalid_argument_of([&] { make_descriptor(learned_config(truncated)); });
  EXPECT_NE(what.find(truncated), std::string::npos) << what;
  // weights for another input size: 32 x 128 loaded as 32 x 256
  const std::string other = weights_for(32, 128);
  what = invalid_argument_of([&] { make_descriptor(learned_config(other, 256)); });
  EXPECT_NE(what.find(other), std::string::npos) << what;
  EXPECT_NE(what.find("32 x 128"), std::string::npos) << what;
  EXPECT_NE(what.find("32 x 256"), std::string::npos) << what;
  // and the right size loads
  EXPECT_NO_THROW(make_descriptor(learned_config(other, 128)));
  fs::remove_all(dir);
}

TEST(LearnedDescriptor, WithoutLibtorchLearnedIsAClearError) {
  if (learned_descriptor_available()) GTEST_SKIP() << "built with libtorch";
  const std::string what = invalid_argument_of([] { make_descriptor(learned_config("")); });
  EXPECT_NE(what.find("built without libtorch"), std::string::npos) << what;
}

TEST(LearnedDescriptor, ShippedWeightsLoad) {
  REQUIRE_TORCH();
  ASSERT_TRUE(fs::exists(default_learned_weights_path())) << default_learned_weights_path();
  DescriptorConfig c;
  c.type = "learned";  // empty weights: the shipped file
  const auto phi = make_descriptor(c);
  EXPECT_EQ(phi->compute(pixel_centre_scan(RangeImageGeometry{}, 1)).size(), 256u);
}
