// The descriptor-overlap check of a run (run.hpp descriptor_overlap) against hand-made samples whose true overlap
// and descriptor distances are known.
#include <gtest/gtest.h>

#include <vector>

#include "kf/reports/run.hpp"

namespace {

using kf::reports::OverlapSample;

// sample i occupies the voxels x = i .. i + width - 1 of one row
OverlapSample row_sample(kf::TimeNs stamp, int first, int width) {
  OverlapSample s{stamp, {}};
  for (int x = first; x < first + width; ++x) s.voxels.push_back(kf::VoxelKey{x, 0, 0});
  return s;
}

TEST(DescriptorOverlap, ADescriptorThatOrdersPairsAsTheOverlapDoesHasRhoMinusOne) {
  // 8 samples 1 voxel apart, 10 voxels wide: every pair overlaps, the less the farther apart; the descriptors
  // (one number, i) are as far apart as the samples, so pairs tie in distance exactly where they tie in overlap
  std::vector<OverlapSample> samples;
  kf::io::DescriptorFile phi;
  for (int i = 0; i < 8; ++i) {
    samples.push_back(row_sample(100 * i, i, 10));
    const float d[1] = {static_cast<float>(i)};
    phi.append(100 * i, 0, d);
  }
  samples.push_back(row_sample(900, 3, 10));  // a sample without a descriptor (its scan had no pose): left out
  const kf::io::DescriptorOverlapMetrics m = kf::reports::descriptor_overlap(phi, samples, 5, 0.5);
  EXPECT_EQ(m.scans, 8);
  EXPECT_EQ(m.pairs, 28u);
  EXPECT_EQ(m.every, 5);
  EXPECT_DOUBLE_EQ(m.voxel_m, 0.5);
  ASSERT_TRUE(m.spearman.has_value());
  EXPECT_NEAR(*m.spearman, -1.0, 1e-12);
  // too few pairs: no figure
  std::vector<OverlapSample> two(samples.begin(), samples.begin() + 2);
  const kf::io::DescriptorOverlapMetrics m2 = kf::reports::descriptor_overlap(phi, two, 5, 0.5);
  EXPECT_EQ(m2.pairs, 1u);
  EXPECT_FALSE(m2.spearman.has_value());
}

TEST(DescriptorOverlap, SamplesEveryFifthScanOrSparserForLongDrives) {
  EXPECT_EQ(kf::reports::overlap_sample_every(40), 5);
  EXPECT_EQ(kf::reports::overlap_sample_every(1250), 5);
  EXPECT_EQ(kf::reports::overlap_sample_every(1251), 6);
  EXPECT_EQ(kf::reports::overlap_sample_every(51600), 207);  // 43 min at 20 Hz: 250 samples at most
}

}  // namespace
