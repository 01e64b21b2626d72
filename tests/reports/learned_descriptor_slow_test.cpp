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

// measured on seed 5 with the shipped weights (reports/learned_descriptor/README.md), asserted with margin
constexpr double kMaxRho = -0.40;            // every (scene, lidar): measured -0.49 (forest os0-32) .. -0.97
constexpr double kStructuredGain = 0.02;     // hallway + campus: learned mean rho below the default's by this
                                             // (measured -0.916 vs -0.876)
constexpr double kMinRecall = 0.5;           // mean recall@1, measured 0.72 (default 1.00: the learned one loses)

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
  // distance falls as overlap rises, in every scene with both sensors; in the structured scenes (hallway,
  // campus) more strongly than with the default
  double learned_structured = 0.0, default_structured = 0.0;
  for (const auto& row : grade["rows"]) {
    if (row["test"] != "spearman") continue;
    EXPECT_LT(row["learned"].get<double>(), kMaxRho) << row.dump();
    if (row["scene"] != "forest") {
      learned_structured += row["learned"].get<double>() / 4.0;
      default_structured += row["polar_histogram"].get<double>() / 4.0;
    }
  }
  std::printf("hallway + campus mean Spearman: learned %.3f default %.3f\n", learned_structured, default_structured);
  EXPECT_LT(learned_structured, default_structured - kStructuredGain);
  EXPECT_GT(learned_recall, kMinRecall);
}
