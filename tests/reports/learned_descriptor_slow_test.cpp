// The shipped learned descriptor graded against the default (polar_histogram) on seed 5, never used in training
// (core/models/learned_descriptor.yaml trains on seeds 101, 102 and validates on 103): Spearman correlation of
// descriptor distance with the true voxel Jaccard overlap per (scene, lidar), and recall@1 on loop revisits,
// with the protocol of tests/sim/descriptor_sim_test.cpp (reports::grade_descriptors). The figures asserted are
// the ones measured for reports/learned_descriptor/README.md, with margin.
#include <gtest/gtest.h>

#include <cstdio>

#include "kf/core/learned_descriptor.hpp"
#include "kf/reports/train_descriptor.hpp"

using namespace kf;

// measured on seed 5 with the shipped weights (reports/learned_descriptor/README.md), asserted with margin. The
// learned descriptor does NOT beat the default overall: it wins only the OS0-32 hallway Spearman (-0.971 vs
// -0.892); elsewhere the default is better (mean Spearman -0.870 vs -0.791, recall@1 1.00 vs 0.93).
constexpr double kMaxRho = -0.40;          // every (scene, lidar): measured -0.478 (campus os0-32) .. -0.971
constexpr double kMaxMeanRho = -0.75;      // measured -0.791
constexpr double kHallwayGain = 0.03;      // hallway os0-32: learned below the default by this (measured 0.079)
constexpr double kMinRecall = 0.85;        // mean recall@1, measured 0.930

TEST(LearnedDescriptorGrade, ShippedWeightsAgainstTheDefaultOnUnseenSeed) {
  if (!learned_descriptor_available()) GTEST_SKIP() << "built without libtorch";
  DescriptorConfig learned_config;
  learned_config.type = "learned";
  const auto learned = make_descriptor(learned_config);
  const auto fallback = make_descriptor();
  const nlohmann::json grade = reports::grade_descriptors({learned.get(), fallback.get()}, 5);
  std::printf("%s\n", grade.dump(2).c_str());
  const auto& mean = grade["mean"];
  const double learned_rho = mean["learned"]["spearman"], default_rho = mean["polar_histogram"]["spearman"];
  const double learned_recall = mean["learned"]["recall@1"], default_recall = mean["polar_histogram"]["recall@1"];
  std::printf("mean Spearman learned %.3f default %.3f; mean recall@1 learned %.3f default %.3f\n", learned_rho,
              default_rho, learned_recall, default_recall);
  // distance falls as overlap rises, in every scene with both sensors; in the OS0-32 hallway more strongly
  // than with the default
  for (const auto& row : grade["rows"]) {
    if (row["test"] != "spearman") continue;
    EXPECT_LT(row["learned"].get<double>(), kMaxRho) << row.dump();
    if (row["scene"] == "hallway" && row["lidar"] == "os0-32") {
      EXPECT_LT(row["learned"].get<double>(), row["polar_histogram"].get<double>() - kHallwayGain) << row.dump();
    }
  }
  EXPECT_LT(learned_rho, kMaxMeanRho);
  EXPECT_GT(learned_recall, kMinRecall);
}
