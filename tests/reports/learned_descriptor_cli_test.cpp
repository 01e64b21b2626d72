// kfsim with the learned descriptor: bad weights in a scenario or a bad training config exit 2 with a message
// naming the file and what was expected, and leave no output folder.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include <unistd.h>

#include "kf/core/learned_descriptor.hpp"
#include "../kfsim_runner.hpp"

namespace fs = std::filesystem;
using kf::test::kfsim;

namespace {
fs::path temp_dir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("kf_learned_cli_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}
}  // namespace

TEST(LearnedDescriptorCli, MissingOrCorruptWeightsExit2NamingTheFile) {
  const fs::path dir = temp_dir("weights");
  const fs::path corrupt = dir / "corrupt.pt";
  std::ofstream(corrupt) << "not weights";
  for (const fs::path& weights : {dir / "missing.pt", corrupt}) {
    const fs::path scenario = dir / "s.yaml";
    std::ofstream(scenario) << "duration: 0.5\nodometry: {keyframe_policy: descriptor, descriptor: {type: learned, "
                               "weights: "
                            << weights.string() << "}}\n";
    const auto r = kfsim("run " + scenario.string() + " --out " + (dir / "run").string());
    EXPECT_EQ(r.code, 2) << r.output;
    if (kf::learned_descriptor_available()) {
      EXPECT_NE(r.output.find(weights.string()), std::string::npos) << r.output;
      EXPECT_NE(r.output.find("descriptor.weights"), std::string::npos) << r.output;
    } else {
      EXPECT_NE(r.output.find("built without libtorch"), std::string::npos) << r.output;
    }
    EXPECT_FALSE(fs::exists(dir / "run")) << r.output;
  }
  fs::remove_all(dir);
}

TEST(LearnedDescriptorCli, BadTrainingConfigExit2NamingTheKey) {
  const fs::path dir = temp_dir("config");
  const fs::path config = dir / "train.yaml";
  std::ofstream(config) << "epochs: 3\nlerning_rate: 0.1\n";
  auto r = kfsim("train-descriptor " + config.string() + " --out " + (dir / "out").string());
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_NE(r.output.find("unknown key 'lerning_rate'"), std::string::npos) << r.output;
  std::ofstream(config) << "seeds: [101]\ntest_seeds: [101]\n";
  r = kfsim("train-descriptor " + config.string() + " --out " + (dir / "out").string());
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_NE(r.output.find("unseen"), std::string::npos) << r.output;
  std::ofstream(config) << "net: {heads: 3}\n";
  r = kfsim("train-descriptor " + config.string() + " --out " + (dir / "out").string());
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_NE(r.output.find("net.d_model"), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(dir / "out"));
  fs::remove_all(dir);
}

TEST(LearnedDescriptorCli, RunWithTheLearnedDescriptorIsTheSameForOneAndTwoThreads) {
  if (!kf::learned_descriptor_available()) GTEST_SKIP() << "built without libtorch";
  const fs::path dir = temp_dir("threads");
  const fs::path scenario = dir / "s.yaml";
  std::ofstream(scenario) << "duration: 1.5\nlidar: {model: os0-32, columns: 512, rate_hz: 10}\n"
                             "odometry: {keyframe_policy: descriptor, descriptor: {type: learned}}\n";
  const auto one = kfsim("run " + scenario.string() + " --out " + (dir / "one").string() + " --threads 1");
  const auto two = kfsim("run " + scenario.string() + " --out " + (dir / "two").string() + " --threads 2");
  ASSERT_EQ(one.code, 0) << one.output;
  ASSERT_EQ(two.code, 0) << two.output;
  for (const char* f : {"default/descriptors.bin", "default/estimate_tum.txt"}) {
    const std::string a = kf::test::read_text(dir / "one" / f);
    EXPECT_FALSE(a.empty()) << f;
    EXPECT_EQ(a, kf::test::read_text(dir / "two" / f)) << f;
  }
  fs::remove_all(dir);
}
