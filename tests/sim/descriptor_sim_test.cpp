// The default descriptor graded against ground truth on simulated drives: over scan pairs, descriptor distance
// falls as the true voxel Jaccard overlap (0.5 m voxels, ground-truth poses) rises (Spearman rank correlation), in
// every scene with both sensors; and on the second lap of a loop the nearest first-lap descriptor was taken within
// 5 m of the query (recall@1); and the distance against true displacement is the same for both sensors with
// unit point weights (the sensor-agnostic property Alg. 1's alpha needs).
#include "kf/core/descriptor.hpp"
#include "kf/core/keyframe_policies.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>

#include "kf/core/metrics.hpp"
#include "kf/reports/stats.hpp"
#include "kf/sim/simulation.hpp"

using namespace kf;

namespace {

/// One simulated scan: ground-truth pose at its stamp, deskewed points (sensor frame at the stamp), descriptor.
struct Sample {
  TimeNs stamp = 0;
  Iso3d T_world_sensor = Iso3d::Identity();
  std::vector<Vec3d> points;
  std::vector<float> descriptor;
};

/// Runs the scenario; keeps every @p keep_every-th scan. Points are deskewed with the ground-truth column poses.
std::vector<Sample> simulate(const sim::Scenario& scenario, int keep_every, bool keep_points) {
  const scenes::Scene scene = scenes::make_scene(scenario.scene, scenario.seed);
  const auto descriptor = make_descriptor();
  std::vector<Sample> out;
  sim::run_simulation(scenario, scene, 2, [&](const sim::SimulationStep& step) {
    if (step.scan.index % keep_every != 0) return;
    Sample s;
    s.stamp = step.scan.stamp;
    s.T_world_sensor = step.T_world_sensor;
    const Iso3d T_sensor_world = step.T_world_sensor.inverse();
    s.points.reserve(step.scan.valid_count());
    for (std::size_t i = 0; i < step.scan.points.size(); ++i) {
      const sim::LidarPoint& p = step.scan.points[i];
      if (p.range == 0) continue;
      const Iso3d& T_world_column = step.scan.T_world_sensor[i % static_cast<std::size_t>(step.scan.columns)];
      s.points.push_back(T_sensor_world * (T_world_column * Vec3d(p.x, p.y, p.z)));
    }
    s.descriptor = descriptor->compute(s.points);
    if (!keep_points) s.points = {};
    out.push_back(std::move(s));
  });
  return out;
}

sim::Scenario drive(const std::string& scene, const std::string& model, double duration_s, double speed) {
  sim::Scenario s;
  s.seed = 5;
  s.duration = duration_s;
  s.scene.type = scene;
  s.scene.hallway.feature_density = 0.3;  // doors and pillars: a featureless corridor looks the same everywhere
  s.scene.forest.loop_radius = 10.0;
  s.scene.campus.loop_radius = 12.0;
  s.vehicle.speed = speed;
  s.lidar.model = model;
  s.lidar.columns = 512;
  s.lidar.rate_hz = 10;
  return s;
}

}  // namespace

// What Alg. 1's alpha means in overlap: per scene and sensor, the median descriptor distance between scans that
// share a third of their voxels (true Jaccard overlap 0.30-0.45; measured 0.115 .. 0.295). The default (0.16) is
// chosen from the accuracy trade-off (reports/tradeoffs/unit_weight) and lies in that range: a keyframe is taken
// where the nearest keyframe shares about a third of the scan in one of the scenes. Both weightings are graded:
// the default unit weights follow the voxel overlap less closely (rho -0.69 .. -0.84) than the range weights
// (-0.81 .. -0.92), whose r / 80 m weight evens out the thinning with range as voxel counting does, but they give
// the same distance for the same displacement with both sensors (DescriptorAgnostic below), which one alpha needs.
constexpr double kAlphaOverlapLow = 0.3, kAlphaOverlapHigh = 0.45;
TEST(DescriptorSpearman, DistanceFallsAsTrueOverlapRises) {
  DescriptorConfig range_weights;
  range_weights.weight = "range";
  const auto by_range = make_descriptor(range_weights);
  std::vector<double> half_overlap_distance;
  for (const char* model : {"os0-32", "os1-128"})
    for (const char* scene : {"forest", "hallway", "campus"}) {
      SCOPED_TRACE(std::string(scene) + " " + model);
      // 10 s at 3 m/s (2 s of it standing still): pairs from 0 to about 20 m apart, every 5th scan (190 pairs)
      const std::vector<Sample> samples = simulate(drive(scene, model, 10.0, 3.0), 5, true);
      std::vector<std::vector<float>> ranged;
      for (const Sample& s : samples) ranged.push_back(by_range->compute(s.points));
      std::vector<double> overlap, distance, distance_range;
      for (std::size_t i = 0; i < samples.size(); ++i)
        for (std::size_t j = i + 1; j < samples.size(); ++j) {
          overlap.push_back(jaccard_overlap(samples[i].points, samples[i].T_world_sensor, samples[j].points,
                                            samples[j].T_world_sensor, 0.5));
          distance.push_back(descriptor_distance(samples[i].descriptor, samples[j].descriptor));
          distance_range.push_back(descriptor_distance(ranged[i], ranged[j]));
        }
      const double rho = reports::spearman(overlap, distance), rho_range = reports::spearman(overlap, distance_range);
      const auto [jmin, jmax] = std::minmax_element(overlap.begin(), overlap.end());
      std::printf("spearman %-8s %-8s rho %.3f (range weights %.3f) over %zu pairs (overlap %.2f..%.2f)\n", scene,
                  model, rho, rho_range, overlap.size(), *jmin, *jmax);
      EXPECT_LT(rho, -0.6);
      EXPECT_LT(rho_range, -0.6);
      std::vector<double> at_half;
      for (std::size_t k = 0; k < overlap.size(); ++k)
        if (overlap[k] >= kAlphaOverlapLow && overlap[k] <= kAlphaOverlapHigh) at_half.push_back(distance[k]);
      if (at_half.size() < 5) continue;
      std::nth_element(at_half.begin(), at_half.begin() + at_half.size() / 2, at_half.end());
      half_overlap_distance.push_back(at_half[at_half.size() / 2]);
      std::printf("alpha   %-8s %-8s median distance at overlap %.2f-%.2f: %.3f (%zu pairs)\n", scene, model,
                  kAlphaOverlapLow, kAlphaOverlapHigh,
                  half_overlap_distance.back(), at_half.size());
    }
  ASSERT_GE(half_overlap_distance.size(), 4u);
  const auto [lo, hi] = std::minmax_element(half_overlap_distance.begin(), half_overlap_distance.end());
  const double alpha = DescriptorKeyframeConfig{}.alpha;
  std::printf("alpha default %.3f, half-overlap distances %.3f .. %.3f\n", alpha, *lo, *hi);
  EXPECT_GE(alpha, *lo);
  EXPECT_LE(alpha, *hi);
}

TEST(DescriptorRecall, SecondLapFindsFirstLapPlace) {
  for (const char* model : {"os0-32", "os1-128"})
    for (const char* scene : {"forest", "campus"}) {
      SCOPED_TRACE(std::string(scene) + " " + model);
      sim::Scenario scenario = drive(scene, model, 1.0, 3.0);
      const double lap_m = scenes::make_scene(scenario.scene, scenario.seed).route.length();
      scenario.duration = 1.5 * lap_m / scenario.vehicle.speed;
      const std::vector<Sample> samples = simulate(scenario, 2, false);
      // queries: scans after one lap of travel; candidates: scans at least half a lap earlier
      double travelled = 0.0;
      std::vector<double> along(samples.size(), 0.0);
      for (std::size_t i = 1; i < samples.size(); ++i) {
        travelled += (samples[i].T_world_sensor.translation() - samples[i - 1].T_world_sensor.translation()).norm();
        along[i] = travelled;
      }
      int queries = 0, hits = 0;
      double sum_error = 0.0;
      for (std::size_t q = 0; q < samples.size(); ++q) {
        if (along[q] < lap_m) continue;
        double best = 1e9;
        std::size_t best_i = 0;
        for (std::size_t c = 0; c < q && along[c] <= along[q] - 0.5 * lap_m; ++c) {
          const double d = descriptor_distance(samples[q].descriptor, samples[c].descriptor);
          if (d < best) best = d, best_i = c;
        }
        ++queries;
        const double error =
            (samples[q].T_world_sensor.translation() - samples[best_i].T_world_sensor.translation()).norm();
        if (error < 5.0) ++hits;
        sum_error += error;
      }
      const double recall = queries > 0 ? static_cast<double>(hits) / queries : 0.0;
      std::printf("recall@1 %-8s %-8s %.3f (%d of %d queries, lap %.1f m, mean match error %.2f m)\n", scene, model,
                  recall, hits, queries, lap_m, queries > 0 ? sum_error / queries : 0.0);
      EXPECT_GT(queries, 10);
      EXPECT_GT(recall, 0.9);
    }
}

namespace {

// median of @p v (copied)
double median_of(std::vector<double> v) {
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2), v.end());
  return v[v.size() / 2];
}

// the median descriptor distance between scans whose true positions are lo..hi metres apart (lo = 0: the scans
// of the 2 s standstill, i.e. the noise floor)
double distance_at(const std::vector<Sample>& samples, const std::vector<std::vector<float>>& d, double lo,
                   double hi) {
  std::vector<double> out;
  for (std::size_t i = 0; i < samples.size(); ++i)
    for (std::size_t j = i + 1; j < samples.size(); ++j) {
      const double m = (samples[i].T_world_sensor.translation() - samples[j].T_world_sensor.translation()).norm();
      if ((lo == 0.0 && m < 1e-3) || (lo > 0.0 && m >= lo && m < hi)) out.push_back(descriptor_distance(d[i], d[j]));
    }
  return out.empty() ? -1.0 : median_of(out);
}

}  // namespace

// Alg. 1 compares the descriptor distance with one alpha for every sensor, so the distance a given displacement
// produces must not depend on the sensor. With unit point weights it does not: the OS0-32 / OS1-128 ratio of the
// median distance 1-2 m and 2-4 m apart stays within 1.15 (measured 1.09) in the forest and on the campus, while
// the range weights give the OS0-32 1.29x the OS1-128's distance here (1.7x at 1024 columns on 45 m loops,
// reports/tradeoffs/unit_weight): the OS0-32's short reach puts its weight in few sparse far returns, which the
// dropouts thin anew every scan. The standstill floor falls with unit weights too.
TEST(DescriptorAgnostic, DistanceAgainstDisplacementIsTheSameForBothSensorsWithUnitWeights) {
  DescriptorConfig unit, range_weights;
  unit.weight = "unit";
  range_weights.weight = "range";
  const auto by_range = make_descriptor(range_weights), by_unit = make_descriptor(unit);
  double worst_unit = 1.0, worst_range = 1.0;
  for (const char* scene : {"forest", "campus"}) {
    // [sensor][weight] -> distance at 1-2 m and 2-4 m, floor
    double at[2][2][3] = {};
    for (int m = 0; m < 2; ++m) {
      const char* model = m == 0 ? "os0-32" : "os1-128";
      const std::vector<Sample> samples = simulate(drive(scene, model, 6.0, 3.0), 2, true);
      for (int w = 0; w < 2; ++w) {
        std::vector<std::vector<float>> d;
        for (const Sample& s : samples) d.push_back((w == 0 ? by_range : by_unit)->compute(s.points));
        at[m][w][0] = distance_at(samples, d, 1.0, 2.0);
        at[m][w][1] = distance_at(samples, d, 2.0, 4.0);
        at[m][w][2] = distance_at(samples, d, 0.0, 0.0);
        std::printf("agnostic %-7s %-8s %-5s 1-2 m %.3f  2-4 m %.3f  standstill %.4f\n", scene, model,
                    w == 0 ? "range" : "unit", at[m][w][0], at[m][w][1], at[m][w][2]);
        for (double v : at[m][w]) EXPECT_GT(v, 0.0) << "no pairs";
      }
    }
    for (int k = 0; k < 2; ++k) {
      const double ratio_range = at[0][0][k] / at[1][0][k], ratio_unit = at[0][1][k] / at[1][1][k];
      worst_range = std::max({worst_range, ratio_range, 1.0 / ratio_range});
      worst_unit = std::max({worst_unit, ratio_unit, 1.0 / ratio_unit});
    }
    for (int m = 0; m < 2; ++m) EXPECT_LT(at[m][1][2], at[m][0][2]) << scene << ": unit weights lower the floor";
  }
  std::printf("agnostic worst OS0-32 / OS1-128 ratio: range weights %.2f, unit weights %.2f\n", worst_range,
              worst_unit);
  EXPECT_LT(worst_unit, 1.15);
  EXPECT_GT(worst_range, 1.2);  // the test tells the two weightings apart
}
