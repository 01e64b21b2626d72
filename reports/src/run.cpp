#include "kf/reports/run.hpp"

#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <memory>
#include <sstream>
#include <thread>

#include "kf/core/descriptor.hpp"
#include "kf/core/metrics.hpp"
#include "kf/core/odometry.hpp"
#include "kf/io/bag.hpp"
#include "kf/io/descriptor_file.hpp"
#include "kf/reports/comparison.hpp"
#include "kf/reports/map_check.hpp"
#include "kf/reports/report.hpp"
#include "kf/reports/stats.hpp"
#include "kf/sim/dataset.hpp"
#include "kf/io/output.hpp"
#include "kf/io/run_metrics.hpp"
#include "kf/io/scan_folder.hpp"
#include "kf/sim/simulation.hpp"

namespace kf::reports {
namespace fs = std::filesystem;
namespace {

// DIR/STEM_tum.txt and DIR/STEM_kitti.txt, written into the run's staging with checked writes
void write_trajectory(const fs::path& dir, const std::string& stem, const std::vector<StampedPose>& poses) {
  std::ostringstream tum, kitti;
  write_tum(tum, poses);
  write_kitti(kitti, poses);
  io::write_file(dir / (stem + "_tum.txt"), tum.str());
  io::write_file(dir / (stem + "_kitti.txt"), kitti.str());
}

// DIR/groundtruth_kitti.txt: the ground truth at the stamps of DIR/estimate_kitti.txt, line for line (KITTI files
// carry no times, so a pair must be line-aligned; the odometry has no pose for the scans it dropped, e.g. inside
// the imu calibration window). Not written when some estimate pose has no ground truth at its stamp (a recorded
// bag's truth topic): then only the TUM files pair. Returns whether it was written.
bool write_kitti_ground_truth(const fs::path& dir, const std::vector<StampedPose>& estimate,
                              const std::vector<StampedPose>& ground_truth) {
  const PoseAssociation pairs = associate_by_time(estimate, ground_truth);
  if (pairs.size() != estimate.size()) return false;
  std::vector<StampedPose> at_estimate;
  for (const auto& [i_est, i_gt] : pairs) at_estimate.push_back(ground_truth[i_gt]);
  std::ostringstream kitti;
  write_kitti(kitti, at_estimate);
  io::write_file(dir / "groundtruth_kitti.txt", kitti.str());
  return true;
}

}  // namespace

std::size_t peak_rss_bytes() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return static_cast<std::size_t>(usage.ru_maxrss) * 1024;  // Linux reports KiB
}

std::size_t current_rss_bytes() {
  // /proc/self/statm: size, resident, ... in pages (proc(5)); 0 where it cannot be read
  std::FILE* f = std::fopen("/proc/self/statm", "r");
  if (f == nullptr) return 0;
  unsigned long size = 0, resident = 0;
  const int n = std::fscanf(f, "%lu %lu", &size, &resident);
  std::fclose(f);
  return n == 2 ? static_cast<std::size_t>(resident) * static_cast<std::size_t>(::sysconf(_SC_PAGESIZE)) : 0;
}

int overlap_sample_every(std::size_t scans) {
  constexpr std::size_t kMaxSamples = 250;
  return static_cast<int>(std::max<std::size_t>(5, (scans + kMaxSamples - 1) / kMaxSamples));
}

io::DescriptorOverlapMetrics descriptor_overlap(const io::DescriptorFile& descriptors,
                                                std::span<const OverlapSample> samples, int every, double voxel_m) {
  // the samples with a descriptor (a scan without a pose has none), in stamp order
  std::map<TimeNs, int> row_at;
  for (int i = 0; i < descriptors.count(); ++i) row_at[descriptors.stamps[static_cast<std::size_t>(i)]] = i;
  std::vector<const OverlapSample*> kept;
  std::vector<std::span<const float>> phi;
  const auto p = static_cast<std::size_t>(descriptors.dimension);
  for (const OverlapSample& s : samples)
    if (const auto it = row_at.find(s.stamp); it != row_at.end()) {
      kept.push_back(&s);
      phi.emplace_back(descriptors.values.data() + static_cast<std::size_t>(it->second) * p, p);
    }
  // every pair: its true overlap and its descriptor distance
  std::vector<double> overlap, distance;
  for (std::size_t i = 0; i < kept.size(); ++i)
    for (std::size_t j = i + 1; j < kept.size(); ++j) {
      overlap.push_back(jaccard_index(kept[i]->voxels, kept[j]->voxels));
      distance.push_back(descriptor_distance(phi[i], phi[j]));
    }
  io::DescriptorOverlapMetrics m;
  m.scans = static_cast<int>(kept.size());
  m.pairs = overlap.size();
  m.every = every;
  m.voxel_m = voxel_m;
  if (overlap.size() >= 3) m.spearman = spearman(overlap, distance);
  return m;
}

std::string scans_csv_header() {
  std::string csv;
  for (const ScanColumn& c : scan_record_columns()) csv += std::string(c.name) + ",";
  return csv + "position_error_m,tilt_error_deg\n";
}

std::string scans_csv_cells(const ScanRecord& record) {
  std::string cells;
  for (const ScanColumn& c : scan_record_columns()) {
    std::string cell = c.text(record);
    for (char& ch : cell)
      if (ch == ',' || ch == '\n') ch = ';';
    cells += cell + ",";
  }
  return cells;
}

std::string pose_error_cells(const PoseErrorSample* e) {
  if (!e) return ",";
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.4f,%.4f", e->position_m, e->tilt_deg);
  return buf;
}

namespace {

// the strategy's map in the estimate's frame: one PCD per keyframe (its points at its pose), or the keyframe-free
// map as map.pcd; with the map check, its Alg. 3 summaries as summary_K.txt (one keyframe id per line)
void write_map_clouds(const fs::path& dir, const Odometry& odometry, const std::optional<io::MapCheckMetrics>& check) {
  fs::create_directories(dir);
  if (const MovingCubeMap* map = odometry.submap_policy().local_map()) {
    io::write_file(dir / "map.pcd", io::pcd_xyz_bytes(map->points()));
    return;
  }
  const KeyframeStore& store = odometry.keyframes();
  for (int id = 0; id < static_cast<int>(store.size()); ++id) {
    char name[32];
    std::snprintf(name, sizeof name, "%06d.pcd", id);
    io::write_file(dir / name, io::pcd_xyz_bytes(keyframe_map_points(store, {id})));
  }
  if (!check) return;
  for (const auto* summary : {&check->summary_75, &check->summary_300}) {
    if (!*summary) continue;
    std::string ids;
    for (const int id : (*summary)->ids) ids += std::to_string(id) + "\n";
    io::write_file(dir / ("summary_" + std::to_string((*summary)->keyframes) + ".txt"), ids);
  }
}

}  // namespace

// ---------------------------------------------------------------------------------------------------------------
// the experiment

namespace {

// Copies @p from into @p to in chunks, then removes it (a spooled file becomes part of its final file).
void append_and_remove(io::OutFile& to, const fs::path& from) {
  std::ifstream in(from, std::ios::binary);
  if (!in) throw io::OutputError(from.string() + ": cannot read back what this run spooled");
  std::string chunk(1 << 20, '\0');
  while (in.read(chunk.data(), static_cast<std::streamsize>(chunk.size())) || in.gcount() > 0)
    to.write(std::string_view(chunk.data(), static_cast<std::size_t>(in.gcount())));
  if (in.bad()) throw io::OutputError(from.string() + ": read error");
  in.close();
  fs::remove(from);
}

constexpr const char* kRowsSpool = "scans.rows";              // scans.csv's cells, before the error cells
constexpr const char* kDescriptorSpool = "descriptors.rows";  // descriptors.bin's records, before its header

}  // namespace

/// One strategy's records on their way to the staging: each record's scans.csv cells and descriptors.bin record
/// are written as it comes, what scoring needs is tallied, and the record is dropped.
struct StrategyRun::Spool {
  fs::path dir;               // STAGING/NAME
  io::OutFile rows;           // NAME/scans.rows
  io::OutFile descriptors;    // NAME/descriptors.rows
  ScanTally tally;
  std::vector<std::pair<TimeNs, bool>> row_keys;  // per row: its stamp, and whether a pose error may match it
  std::uint32_t descriptor_count = 0;
  int dimension = -1;         // -1: no descriptor yet
  io::DescriptorFile overlap;  // the descriptors of the overlap samples' scans (the overlap check's input)

  void add(const ScanRecord& r, bool overlap_sample) {
    rows.write(scans_csv_cells(r) + "\n");
    row_keys.emplace_back(r.stamp, r.status != ScanStatus::kNonIncreasingStamp);
    tally.add(r);
    // one descriptor per estimated pose, in trajectory order (the summarizer pairs them with estimate_tum.txt);
    // a scan's bytes are its returns as float32 x y z, as the summarizer counts dataset scans
    if (r.descriptor.empty()) return;
    if (dimension < 0) dimension = static_cast<int>(r.descriptor.size());
    if (static_cast<int>(r.descriptor.size()) != dimension)
      throw std::logic_error("descriptors.bin: descriptor of length " + std::to_string(r.descriptor.size()) +
                             " after ones of length " + std::to_string(dimension));
    descriptors.write(io::encode_descriptor_record(r.stamp, 12u * r.valid_points, r.descriptor));
    ++descriptor_count;
    if (overlap_sample) overlap.append(r.stamp, 12u * r.valid_points, r.descriptor);
  }
};

StrategyRun::StrategyRun(std::vector<sim::Strategy> strategies, const fs::path& out, bool force, int threads)
    : strategies_(std::move(strategies)),
      threads_(threads > 0 ? threads : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()))) {
  for (const sim::Strategy& s : strategies_) odometries_.push_back(std::make_unique<Odometry>(s.odometry));
  // the staging, and in it the files that grow scan by scan
  staged_ = std::make_unique<io::StagedOutput>(out, force, io::OutputKind::Folder, "run");
  const fs::path& tmp = staged_->staging();
  memory_ = io::OutFile(tmp / "memory.csv");
  memory_.write("index,stamp_ns,rss_bytes\n");
  for (const sim::Strategy& s : strategies_) {
    auto spool = std::make_unique<Spool>();
    spool->dir = tmp / s.name;
    fs::create_directories(spool->dir);
    spool->rows = io::OutFile(spool->dir / kRowsSpool);
    spool->descriptors = io::OutFile(spool->dir / kDescriptorSpool);
    spools_.push_back(std::move(spool));
  }
}

StrategyRun::~StrategyRun() = default;

void StrategyRun::add_scan(const OdometryScan& scan, std::span<const ImuSample> imu) {
  io::throw_if_interrupted();
  const std::size_t workers = std::min(odometries_.size(), static_cast<std::size_t>(threads_));
  if (workers <= 1) {
    for (auto& odometry : odometries_) odometry->register_scan(scan, imu);
  } else {
    // each worker takes the next strategy until none is left; the scan and the imu are only read
    std::atomic<std::size_t> next{0};
    std::vector<std::thread> pool;
    for (std::size_t w = 0; w < workers; ++w)
      pool.emplace_back([&] {
        for (std::size_t i = next++; i < odometries_.size(); i = next++) odometries_[i]->register_scan(scan, imu);
      });
    for (std::thread& t : pool) t.join();
  }
  // each strategy's records go to the staging and are forgotten; then the memory after the scan
  const bool sampled = !overlap_.empty() && overlap_.back().stamp == scan.stamp;  // this scan's true occupancy
  for (std::size_t i = 0; i < odometries_.size(); ++i)
    for (const ScanRecord& r : odometries_[i]->take_records()) spools_[i]->add(r, sampled);
  memory_.write(std::to_string(scans_++) + "," + std::to_string(scan.stamp) + "," +
                std::to_string(current_rss_bytes()) + "\n");
}

io::RunMetrics StrategyRun::write(io::RunMetrics m, const ReportOptions* report) {
  // score each strategy against ground truth; what went wrong, in words (empty: nothing)
  std::vector<RunScore> scores;
  for (std::size_t i = 0; i < strategies_.size(); ++i) {
    const Spool& spool = *spools_[i];
    scores.push_back(
        score_run(*odometries_[i], spool.tally, ground_truth_, degenerate_axis_ ? &degenerate_axis_ : nullptr));
    const RunScore& score = scores.back();
    const std::string& name = strategies_[i].name;
    if (score.scans_not_ok > 0) m.failures.push_back(name + ": " + std::to_string(score.scans_not_ok) + " scans not ok");
    if (score.frozen) m.failures.push_back(name + ": estimate frozen: it moved less than half the true path");
    if (odometries_[i]->trajectory().empty()) m.failures.push_back(name + ": no estimate: every scan was dropped");
    if (!overlap_.empty())
      scores.back().metrics.descriptor_overlap =
          descriptor_overlap(spool.overlap, overlap_, overlap_every_, kOverlapVoxelM);
    if (map_check_) {
      const std::vector<StampedPose>& estimate = odometries_[i]->trajectory();
      const PoseAssociation pairs = associate_by_time(estimate, ground_truth_);
      if (!pairs.empty())
        scores.back().metrics.map_check = map_check_(
            *odometries_[i], ground_truth_[pairs.front().second].T * estimate[pairs.front().first].T.inverse());
    }
    m.strategies.push_back({name, scores.back().metrics});
  }
  if (!ground_truth_.empty()) m.path_length_m = path_length(ground_truth_);
  // one process runs every strategy: its peak RSS covers all of them (keyframe bytes are per strategy, exact)
  m.peak_rss_bytes = peak_rss_bytes();

  // finish the files in the staging (metrics.json last), then swap it into place:
  //   DIR/groundtruth_tum.txt, DIR/comparison.md, DIR/memory.csv,
  //   DIR/<strategy>/{estimate_*, groundtruth_kitti.txt, scans.csv, descriptors.bin, metrics.json}
  const fs::path& tmp = staged_->staging();
  memory_.close();
  if (!ground_truth_.empty()) {
    std::ostringstream tum;
    write_tum(tum, ground_truth_);
    io::write_file(tmp / "groundtruth_tum.txt", tum.str());
  }
  for (std::size_t i = 0; i < strategies_.size(); ++i) {
    Spool& spool = *spools_[i];
    const fs::path& dir = spool.dir;
    write_trajectory(dir, "estimate", odometries_[i]->trajectory());
    if (!ground_truth_.empty() && !write_kitti_ground_truth(dir, odometries_[i]->trajectory(), ground_truth_))
      std::fprintf(stderr, "kfsim: %s: some estimate poses have no ground truth at their stamp: no "
                   "groundtruth_kitti.txt (pair the TUM files by time)\n", strategies_[i].name.c_str());
    // scans.csv: the spooled cells, each row with its pose error (by stamp)
    spool.rows.close();
    {
      std::map<TimeNs, PoseErrorSample> error_at;
      for (const PoseErrorSample& e : scores[i].pose_errors) error_at[e.t] = e;
      io::OutFile csv(dir / "scans.csv");
      csv.write(scans_csv_header());
      std::ifstream rows(dir / kRowsSpool);
      std::string line;
      for (const auto& [stamp, may_match] : spool.row_keys) {
        if (!std::getline(rows, line)) throw io::OutputError((dir / kRowsSpool).string() + ": fewer rows than scans");
        const auto e = error_at.find(stamp);
        csv.write(line + pose_error_cells(may_match && e != error_at.end() ? &e->second : nullptr) + "\n");
      }
      csv.close();
      rows.close();
      fs::remove(dir / kRowsSpool);
    }
    // descriptors.bin: the header, then the spooled records
    spool.descriptors.close();
    {
      io::OutFile bin(dir / io::kDescriptorFileName);
      bin.write(io::encode_descriptor_header(spool.descriptor_count,
                                             static_cast<std::uint32_t>(std::max(0, spool.dimension))));
      append_and_remove(bin, dir / kDescriptorSpool);
      bin.close();
    }
    io::write_metrics(dir / "metrics.json", scores[i].metrics);
    if (keep_clouds_) write_map_clouds(dir / "keyframes", *odometries_[i], scores[i].metrics.map_check);
  }
  io::write_file(tmp / "comparison.md", comparison_table(m.strategies));
  io::write_metrics(tmp / "metrics.json", m);
  // report.md with its figures and snapshots, from the files just written (it needs ground truth)
  if (report != nullptr && !ground_truth_.empty()) write_report(tmp, *report);
  staged_->commit();  // an older run is replaced only when forced, and never lost
  return m;
}

io::RunMetrics run_experiment(const sim::Scenario& scenario, const fs::path& out, bool force, int threads) {
  sim::check_output_dir(out, force, "run");

  // every strategy's odometry sees what the robot would: scans, the imu and the extrinsic calibration
  std::vector<sim::Strategy> strategies = sim::run_strategies(scenario);
  for (sim::Strategy& s : strategies) s.odometry = sim::odometry_config(scenario, s.odometry);
  // a drive that ends inside the odometry's IMU calibration window leaves no scan to estimate: refuse it
  const double scan_period_s = 1.0 / scenario.lidar.rate_hz;
  for (const sim::Strategy& s : strategies)
    if (s.odometry.use_imu && s.odometry.imu_calibration_s > 0.0 &&
        scenario.duration < s.odometry.imu_calibration_s + 2.0 * scan_period_s) {
      std::ostringstream msg;
      msg << "scenario '" << scenario.name << "': duration " << scenario.duration << " s leaves strategy '" << s.name
          << "' no scan to estimate: it calibrates its IMU over the first " << s.odometry.imu_calibration_s
          << " s (odometry.imu_calibration) and needs two scans after that (" << 2.0 * scan_period_s
          << " s at lidar.rate_hz " << scenario.lidar.rate_hz << "); make duration at least "
          << s.odometry.imu_calibration_s + 2.0 * scan_period_s << " s";
      throw sim::ConfigError(msg.str());
    }
  StrategyRun run(std::move(strategies), out, force, scenario.strategy_threads);

  // simulate once; every strategy estimates scan by scan on the same scans; keep the ground truth at the stamps
  // as a bag or pose file carries it (rotation through its quaternion: a run on the simulation's bag is scored
  // against bit-identical poses)
  const scenes::Scene scene = scenes::make_scene(scenario.scene, scenario.seed);
  const int overlap_every =
      overlap_sample_every(static_cast<std::size_t>(std::ceil(scenario.duration * scenario.lidar.rate_hz)));
  if (scene.degenerate_axis)
    run.set_degenerate_axis([field = *scene.degenerate_axis](const Vec3d& p) { return field.at(p); });
  // the map check's ground truth: the voxels of every true return (what the sensor saw)
  sim::VoxelSet seen(scenario.map_check.voxel_m);
  const sim::SimulationSummary sim_summary =
      sim::run_simulation(scenario, scene, threads, [&](const sim::SimulationStep& step) {
        if (scenario.map_check.enabled)
          for (const Vec3d& p : step.scan.world_points()) seen.insert(p);
        // the true occupancy of every k-th scan, for the descriptor-overlap check
        if (step.scan.index % overlap_every == 0)
          run.add_overlap_sample({step.scan.stamp, voxel_keys(step.scan.world_points(), Iso3d::Identity(),
                                                              kOverlapVoxelM)},
                                 overlap_every);
        run.add_scan(sim::to_odometry_scan(step.scan), step.imu);
        run.add_truth(StampedPose{step.scan.stamp, io::as_written_to_bag(step.T_world_sensor)});
      });

  // what the simulation adds to metrics.json: the scenario, the vehicle, its failure
  const sim::VehicleStatus& v = sim_summary.vehicle;
  io::RunMetrics m;
  m.scenario = sim::to_json(scenario);
  m.vehicle = io::VehicleMetrics{v.finished, v.route_fraction, v.off_route, v.stuck, v.max_cross_track, v.distance,
                                 v.message};
  if (v.off_route || v.stuck)
    m.failures.push_back(std::string("vehicle ") + (v.stuck ? "stuck" : "off route") + ": " + v.message);
  m.wall_seconds = sim_summary.wall_seconds;
  ReportOptions report;
  report.threads = threads;
  // each map against the true surfaces (the scene's BVH built again: the simulation's is gone)
  std::unique_ptr<sim::RayCaster> caster;
  std::unique_ptr<sim::SurfaceDistance> surfaces;
  if (scenario.map_check.enabled) {
    caster = std::make_unique<sim::RayCaster>(scene);
    surfaces = std::make_unique<sim::SurfaceDistance>(scene, *caster);
    run.keep_map_clouds(scenario.map_check.keep_clouds);
    run.set_map_check([&](const Odometry& odometry, const Iso3d& T_truth_estimate) {
      return check_map(odometry, T_truth_estimate, *surfaces, seen, scenario.map_check.max_distance_m, {}, threads);
    });
  }
  return run.write(m, &report);
}

int run_exit_code(const io::RunMetrics& metrics) {
  if (metrics.vehicle && (metrics.vehicle->off_route || metrics.vehicle->stuck)) return 3;
  return metrics.failures.empty() ? 0 : 4;
}

}  // namespace kf::reports
