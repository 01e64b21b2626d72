// kfsim score (score.hpp): another system's trajectory read, matched with the dataset's ground truth, scored by
// run.hpp's score_trajectory and written as a run folder.
#include "kf/reports/score.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <map>
#include <sstream>

#include "kf/core/metrics.hpp"
#include "kf/core/scan_record.hpp"
#include "kf/io/bag.hpp"
#include "kf/io/output.hpp"
#include "kf/io/scan_folder.hpp"
#include "kf/reports/comparison.hpp"
#include "kf/reports/run.hpp"
#include "kf/sim/dataset.hpp"

namespace kf::reports {
namespace fs = std::filesystem;
namespace {

// ---------------------------------------------------------------------------------------------------------------
// reading text trajectories

/// "sec[.frac]" as exact ns (a fraction beyond 9 digits is rounded); other number forms (exponents) through
/// strtod. False for anything that is not a finite number >= 0.
bool parse_seconds(const std::string& text, TimeNs& t) {
  const std::size_t dot = text.find('.');
  const std::string whole = text.substr(0, dot), frac = dot == std::string::npos ? "" : text.substr(dot + 1);
  const auto digits = [](const std::string& s) {
    return std::all_of(s.begin(), s.end(), [](char c) { return c >= '0' && c <= '9'; });
  };
  if (!whole.empty() && whole.size() <= 10 && digits(whole) && digits(frac) && (!frac.empty() || dot == std::string::npos)) {
    TimeNs ns = 0;
    for (std::size_t i = 0; i < 9; ++i) ns = ns * 10 + (i < frac.size() ? frac[i] - '0' : 0);
    if (frac.size() > 9 && frac[9] >= '5') ++ns;
    t = std::stoll(whole) * kNsPerSec + ns;
    return true;
  }
  char* end = nullptr;
  const double s = std::strtod(text.c_str(), &end);
  if (end == text.c_str() || *end != '\0' || !std::isfinite(s) || s < 0.0 || s > 9e9) return false;
  t = static_cast<TimeNs>(std::llround(s * 1e9));
  return true;
}

/// The whitespace-separated words of a line.
std::vector<std::string> words_of(const std::string& line) {
  std::istringstream in(line);
  std::vector<std::string> out;
  for (std::string w; in >> w;) out.push_back(w);
  return out;
}

/// One number of a trajectory line; throws naming the place for a non-number or a non-finite value.
double number_of(const std::string& word, const std::string& where) {
  char* end = nullptr;
  const double v = std::strtod(word.c_str(), &end);
  if (end == word.c_str() || *end != '\0')
    throw io::InputError(where + "not a number: '" + word + "' (not a trajectory?)");
  if (!std::isfinite(v)) throw io::InputError(where + "not a finite number: '" + word + "'");
  return v;
}

/// Data lines of a text file with their numbers (blank lines and '#' comments skipped).
std::vector<std::pair<int, std::string>> data_lines(const fs::path& file) {
  std::error_code ec;
  if (!fs::is_regular_file(file, ec)) throw io::InputError(file.string() + ": no such file");
  std::ifstream in(file, std::ios::binary);
  if (!in) throw io::InputError(file.string() + ": cannot open");
  std::vector<std::pair<int, std::string>> out;
  std::string line;
  for (int number = 1; std::getline(in, line); ++number) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.find('\0') != std::string::npos)
      throw io::InputError(file.string() + ":" + std::to_string(number) + ": binary data: not a trajectory");
    const std::size_t first = line.find_first_not_of(" \t");
    if (first == std::string::npos || line[first] == '#') continue;
    out.emplace_back(number, line);
  }
  if (in.bad()) throw io::InputError(file.string() + ": read error");
  return out;
}

/// A rotation from a quaternion (x y z w) or a 3 x 3 matrix as written: normalised, refused when it is none.
Mat3d rotation_of_quaternion(double x, double y, double z, double w, const std::string& where) {
  const Eigen::Quaterniond q(w, x, y, z);
  if (std::abs(q.norm() - 1.0) > 1e-2)
    throw io::InputError(where + "the quaternion's norm is " + std::to_string(q.norm()) + ", not 1");
  return q.normalized().toRotationMatrix();
}

Mat3d rotation_of_matrix(const Mat3d& R, const std::string& where) {
  if ((R.transpose() * R - Mat3d::Identity()).cwiseAbs().maxCoeff() > 1e-3 || R.determinant() < 0.0)
    throw io::InputError(where + "the 3 x 3 part is not a rotation matrix");
  return Eigen::Quaterniond(R).normalized().toRotationMatrix();
}

EstimateFile read_text_trajectory(const fs::path& file, std::string format, const std::vector<TimeNs>& scan_stamps) {
  const std::vector<std::pair<int, std::string>> lines = data_lines(file);
  if (lines.empty()) throw io::InputError(file.string() + ":1: no poses: not a trajectory");
  const auto where = [&](int line) { return file.string() + ":" + std::to_string(line) + ": "; };
  if (format == "auto") {
    const std::size_t n = words_of(lines.front().second).size();
    if (n != 8 && n != 12)
      throw io::InputError(where(lines.front().first) + std::to_string(n) +
                           " columns: not a trajectory (TUM has 8: t tx ty tz qx qy qz qw; KITTI 12: a 3 x 4 pose)");
    format = n == 8 ? "tum" : "kitti";
  }
  const std::size_t columns = format == "tum" ? 8 : 12;
  if (format == "kitti" && lines.size() > scan_stamps.size())
    throw io::InputError(where(lines[scan_stamps.size()].first) + "KITTI pose " + std::to_string(scan_stamps.size() + 1) +
                         ", but the ground truth has only " + std::to_string(scan_stamps.size()) +
                         " scan stamps (a KITTI file carries no times: line i is a scan's)");
  EstimateFile e;
  e.format = format;
  const std::size_t first_scan = scan_stamps.size() - (format == "kitti" ? lines.size() : 0);
  for (std::size_t k = 0; k < lines.size(); ++k) {
    const auto& [line, text] = lines[k];
    const std::string at = where(line);
    const std::vector<std::string> w = words_of(text);
    if (w.size() != columns)
      throw io::InputError(at + std::to_string(w.size()) + " columns, expected " + std::to_string(columns) + " (" +
                           (format == "tum" ? "TUM: t tx ty tz qx qy qz qw" : "KITTI: r11 r12 r13 tx r21 .. tz") + ")");
    StampedPose p;
    if (format == "tum") {
      (void)number_of(w[0], at);  // a non-number or NaN stamp is named as such
      if (!parse_seconds(w[0], p.t)) throw io::InputError(at + "the stamp '" + w[0] + "' is not a time >= 0 [s]");
      double v[7];
      for (int i = 0; i < 7; ++i) v[i] = number_of(w[static_cast<std::size_t>(i + 1)], at);
      p.T.linear() = rotation_of_quaternion(v[3], v[4], v[5], v[6], at);
      p.T.translation() = Vec3d(v[0], v[1], v[2]);
    } else {
      Eigen::Matrix<double, 3, 4> M;
      for (int i = 0; i < 12; ++i) M(i / 4, i % 4) = number_of(w[static_cast<std::size_t>(i)], at);
      p.t = scan_stamps[first_scan + k];
      p.T.linear() = rotation_of_matrix(M.leftCols<3>(), at);
      p.T.translation() = M.col(3);
    }
    if (!e.poses.empty() && p.t <= e.poses.back().t) {
      char msg[160];
      std::snprintf(msg, sizeof(msg), "stamp %.9f s is not after the previous pose's (%.9f s, line %d): stamps must "
                    "increase", to_sec(p.t), to_sec(e.poses.back().t), e.lines.back());
      throw io::InputError(at + msg);
    }
    e.poses.push_back(p);
    e.lines.push_back(line);
  }
  return e;
}

/// True when @p file starts as a ROS 1 bag ("#ROSBAG V2.0") or an MCAP file (ROS 2) does.
bool starts_with_bag_header(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  char head[13] = {};
  in.read(head, 13);
  const std::string h(head, static_cast<std::size_t>(in.gcount()));
  return h == "#ROSBAG V2.0\n" || h.rfind("\x89MCAP0\r\n", 0) == 0;
}

// ---------------------------------------------------------------------------------------------------------------
// ground truth

nlohmann::json read_json_file(const fs::path& file) {
  std::ifstream in(file);
  if (!in) throw io::InputError(file.string() + ": cannot open");
  const nlohmann::json j = nlohmann::json::parse(in, nullptr, false);
  if (j.is_discarded() || !j.is_object()) throw io::InputError(file.string() + ": not a JSON object");
  return j;
}

/// T_base_sensor of a dataset: the inverse of metadata.json's imu_to_sensor_transform (T_sensor_base, mm).
Iso3d dataset_extrinsic(const fs::path& metadata_file) {
  const nlohmann::json j = read_json_file(metadata_file);
  const nlohmann::json::json_pointer ptr("/imu_intrinsics/imu_to_sensor_transform");
  if (!j.contains(ptr) || !j[ptr].is_array() || j[ptr].size() != 16)
    throw io::InputError(metadata_file.string() + ": no imu_intrinsics.imu_to_sensor_transform (16 numbers)");
  Eigen::Matrix4d M;
  for (int i = 0; i < 16; ++i) M(i / 4, i % 4) = j[ptr][static_cast<std::size_t>(i)].get<double>();
  Iso3d T_sensor_base = Iso3d::Identity();
  T_sensor_base.linear() = M.topLeftCorner<3, 3>();
  T_sensor_base.translation() = M.topRightCorner<3, 1>() / 1000.0;
  return T_sensor_base.inverse();
}

/// Index of the pose stamped exactly @p t, or none.
std::optional<std::size_t> exact_index(const std::vector<StampedPose>& poses, TimeNs t) {
  const auto it = std::lower_bound(poses.begin(), poses.end(), t,
                                   [](const StampedPose& p, TimeNs v) { return p.t < v; });
  if (it == poses.end() || it->t != t) return std::nullopt;
  return static_cast<std::size_t>(it - poses.begin());
}

// ---------------------------------------------------------------------------------------------------------------
// what the folder holds

/// Keyframe stamps: a TUM file's first column or one stamp a line.
std::vector<TimeNs> read_keyframe_stamps(const fs::path& file) {
  std::vector<TimeNs> stamps;
  for (const auto& [line, text] : data_lines(file)) {
    const std::string at = file.string() + ":" + std::to_string(line) + ": ";
    const std::vector<std::string> w = words_of(text);
    if (w.size() != 1 && w.size() != 8)
      throw io::InputError(at + std::to_string(w.size()) + " columns, expected 1 (a stamp [s]) or 8 (TUM)");
    for (const std::string& word : w) (void)number_of(word, at);
    TimeNs t = 0;
    if (!parse_seconds(w[0], t)) throw io::InputError(at + "the stamp '" + w[0] + "' is not a time >= 0 [s]");
    stamps.push_back(t);
  }
  return stamps;
}

/// scans.csv as far as an external system tells: every column of kfsim run's, one row per scored pose; the
/// stamp, status ok, the truth-derived degenerate flag, keyframe_added where a keyframe was given, the 4-DoF
/// errors; every other cell empty.
std::string external_scans_csv(const std::vector<StampedPose>& estimate, const std::vector<bool>& flagged,
                               const std::vector<bool>& keyframe, const std::vector<PoseErrorSample>& errors) {
  std::map<TimeNs, PoseErrorSample> error_at;
  for (const PoseErrorSample& e : errors) error_at[e.t] = e;
  std::string csv;
  for (const ScanColumn& c : scan_record_columns()) csv.append(c.name).append(",");
  csv += "position_error_m,tilt_error_deg\n";
  for (std::size_t i = 0; i < estimate.size(); ++i) {
    for (const ScanColumn& c : scan_record_columns()) {
      const std::string name = c.name;
      if (name == "index") csv += std::to_string(i);
      if (name == "stamp_ns") csv += std::to_string(estimate[i].t);
      if (name == "status") csv += "ok";
      if (name == "degenerate") csv += flagged[i] ? "1" : "0";
      if (name == "keyframe_added") csv += keyframe[i] ? "1" : "0";
      if (name == "keyframe_reason" && keyframe[i]) csv += "external";
      csv += ",";
    }
    const auto e = error_at.find(estimate[i].t);
    csv += pose_error_cells(e != error_at.end() ? &e->second : nullptr);
    csv += "\n";
  }
  return csv;
}

std::string text_of(const std::vector<StampedPose>& poses, bool kitti) {
  std::ostringstream out;
  if (kitti) write_kitti(out, poses);
  else write_tum(out, poses);
  return out.str();
}

}  // namespace

ScoreTruth load_score_truth(const fs::path& input, const std::string& truth_topic) {
  ScoreTruth truth;
  std::error_code ec;
  if (fs::is_directory(input, ec)) {
    // a dataset: truth at the scan stamps, the physics-rate base poses, the extrinsic, the scene's axis
    truth.kind = "dataset";
    if (!fs::is_regular_file(input / "manifest.json", ec))
      throw io::InputError(input.string() + ": not a kfsim dataset (no manifest.json; write one with kfsim simulate)");
    const nlohmann::json manifest = read_json_file(input / "manifest.json");
    if (manifest.contains("scenario")) truth.scenario = manifest["scenario"];
    truth.at_scans = io::read_tum(input / "poses_tum.txt");
    if (fs::is_regular_file(input / "base_poses_tum.txt", ec)) truth.base = io::read_tum(input / "base_poses_tum.txt");
    truth.T_base_sensor = dataset_extrinsic(input / "metadata.json");
    if (fs::is_regular_file(input / "scene.json", ec)) {
      const nlohmann::json scene = read_json_file(input / "scene.json");
      if (scene.contains("degenerate_axis") && scene["degenerate_axis"].is_array() &&
          scene["degenerate_axis"].size() == 3)
        truth.degenerate_axis = Vec3d(scene["degenerate_axis"][0].get<double>(), scene["degenerate_axis"][1].get<double>(),
                                      scene["degenerate_axis"][2].get<double>());
    }
    truth.interpolation = truth.base.empty()
                              ? "between scan stamps: poses_tum.txt interpolated (linear, slerp)"
                              : "between scan stamps: base_poses_tum.txt (physics rate) interpolated (linear, slerp), "
                                "times T_base_sensor from metadata.json";
  } else if (fs::is_regular_file(input, ec)) {
    // a bag: its truth topic, and T_imu_sensor (the IMU sits at the base) from /tf_static
    truth.kind = "bag";
    io::require_bag_support(input);
    truth.at_scans = io::read_bag_poses(input, truth_topic);
    const io::BagInfo info = io::inspect_bag(input, io::BagTopics{});
    if (info.imu_frame != info.points_frame &&
        !io::find_transform(info.static_transforms, info.imu_frame, info.points_frame, truth.T_base_sensor))
      truth.T_base_sensor = Iso3d::Identity();
    truth.scenario = {{"name", input.stem().string()}};
    truth.interpolation = "between truth messages: " + truth_topic + " interpolated (linear, slerp)";
  } else {
    throw io::InputError(input.string() + ": no such dataset folder or bag");
  }
  if (truth.at_scans.empty()) throw io::InputError(input.string() + ": no ground-truth poses");
  return truth;
}

EstimateFile read_estimate(const fs::path& file, const std::string& format, const std::string& topic,
                           const std::vector<TimeNs>& scan_stamps) {
  std::error_code ec;
  if (!fs::is_regular_file(file, ec)) throw io::InputError(file.string() + ": no such file");
  const bool bag = format == "bag" || (format == "auto" && starts_with_bag_header(file));
  if (!bag) {
    if (!topic.empty()) throw std::invalid_argument("--topic " + topic + ": " + file.string() + " is not a bag");
    return read_text_trajectory(file, format, scan_stamps);
  }
  if (topic.empty())
    throw std::invalid_argument(file.string() + ": a bag: give the pose topic with --topic (nav_msgs/Odometry or "
                                "geometry_msgs/PoseStamped)");
  io::require_bag_support(file);
  EstimateFile e;
  e.format = "bag";
  e.poses = io::read_bag_poses(file, topic);
  for (std::size_t i = 0; i < e.poses.size(); ++i) e.lines.push_back(static_cast<int>(i) + 1);
  return e;
}

std::optional<Iso3d> truth_at(const ScoreTruth& truth, TimeNs t) {
  // a scan stamp: the pose there; else interpolated on the base poses (the sensor through the extrinsic)
  if (const auto i = exact_index(truth.at_scans, t)) return truth.at_scans[*i].T;
  const std::vector<StampedPose>& on = truth.base.empty() ? truth.at_scans : truth.base;
  if (t < on.front().t || t > on.back().t) return std::nullopt;
  const Iso3d T = interpolate_pose(on, t);
  return truth.base.empty() ? T : Iso3d(T * truth.T_base_sensor);
}

namespace {

/// The estimate's poses inside the truth's time span (in the frame scored), each with the truth at its stamp.
struct MatchedPoses {
  std::vector<StampedPose> estimate, truth;
  std::size_t interpolated = 0;  // poses between scan stamps (the truth interpolated)
  std::size_t left_out = 0;      // poses outside the truth's span
};

/// Matches @p file's poses with the truth; none inside its span is an error naming both spans, some outside are
/// said on stderr.
MatchedPoses match_with_truth(const ScoreTruth& truth, const EstimateFile& file, const ScoreOptions& o) {
  MatchedPoses matched;
  for (const StampedPose& p : file.poses) {
    const std::optional<Iso3d> T_gt = truth_at(truth, p.t);
    if (!T_gt) continue;
    matched.estimate.push_back({p.t, o.frame == "base" ? Iso3d(p.T * truth.T_base_sensor) : p.T});
    matched.truth.push_back({p.t, *T_gt});
    if (!exact_index(truth.at_scans, p.t)) ++matched.interpolated;
  }
  if (matched.estimate.empty())
    throw io::InputError(o.estimate.string() + ":" + std::to_string(file.lines.front()) + ": no overlap in time: the " +
                         std::to_string(file.poses.size()) + " poses span " + std::to_string(to_sec(file.poses.front().t)) +
                         " .. " + std::to_string(to_sec(file.poses.back().t)) + " s, the ground truth " +
                         std::to_string(to_sec(truth.at_scans.front().t)) + " .. " +
                         std::to_string(to_sec(truth.at_scans.back().t)) + " s");
  matched.left_out = file.poses.size() - matched.estimate.size();
  if (matched.left_out > 0)
    std::fprintf(stderr, "kfsim: score: %s: %zu of %zu poses lie outside the ground truth's time span: left out\n",
                 o.estimate.c_str(), matched.left_out, file.poses.size());
  return matched;
}

/// The estimate poses that keyframes mark: each keyframe stamp marks the nearest pose.
std::vector<bool> keyframe_marks(const std::vector<StampedPose>& estimate, const std::vector<TimeNs>& keyframe_stamps) {
  std::vector<bool> keyframe(estimate.size(), false);
  for (TimeNs t : keyframe_stamps) {
    const auto it = std::lower_bound(estimate.begin(), estimate.end(), t,
                                     [](const StampedPose& p, TimeNs v) { return p.t < v; });
    std::size_t i = static_cast<std::size_t>(it - estimate.begin());
    if (i == estimate.size() || (i > 0 && t - estimate[i - 1].t < estimate[i].t - t)) i = i > 0 ? i - 1 : 0;
    keyframe[i] = true;
  }
  return keyframe;
}

/// What a system tells besides its trajectory, into its metrics: the scans scored, its keyframes, map bytes.
void add_external_facts(io::StrategyMetrics& m, const ScoreTruth& truth, std::size_t scored,
                        const std::vector<TimeNs>& keyframe_stamps, const ScoreOptions& o) {
  m.path_length_m = path_length(truth.at_scans);  // the true path over the scans, as kfsim run's
  m.scans = scored;
  m.status_counts = {{"ok", static_cast<int>(scored)}};
  m.keyframes.policy = "external";
  m.submap.policy = "external";
  if (!o.keyframes.empty()) {
    m.keyframes.count = keyframe_stamps.size();
    m.keyframes.reasons = {{"external", static_cast<int>(keyframe_stamps.size())}};
  }
  if (o.map_bytes) m.keyframes.bytes = m.odometry_map_bytes = *o.map_bytes;
}

/// The run's "input" in metrics.json: what was scored against what, and how the poses were matched.
nlohmann::json score_input(const ScoreOptions& o, const ScoreTruth& truth, const EstimateFile& file,
                           const MatchedPoses& matched, std::size_t scan_stamps) {
  nlohmann::json input = {{"kind", "score"},
                          {"truth", o.input.string()},
                          {"truth_kind", truth.kind},
                          {"estimate", o.estimate.string()},
                          {"format", file.format},
                          {"frame", o.frame},
                          {"estimate_poses", file.poses.size()},
                          {"scored_poses", matched.estimate.size()},
                          {"left_out_outside_truth", matched.left_out},
                          {"interpolated_poses", matched.interpolated},
                          {"interpolation", truth.interpolation},
                          {"degenerate_flags", truth.degenerate_axis ? "every pose (the scene's degenerate axis)"
                                                                     : "none (the scene has no degenerate axis)"}};
  if (!o.topic.empty()) input["topic"] = o.topic;
  if (truth.kind == "bag") input["truth_topic"] = o.truth_topic;
  if (file.format == "kitti")
    input["kitti_times"] = "the last " + std::to_string(file.poses.size()) + " of " + std::to_string(scan_stamps) +
                           " scan stamps";
  if (o.frame == "base") {
    const Eigen::Quaterniond q(truth.T_base_sensor.linear());
    const Vec3d t = truth.T_base_sensor.translation();
    input["T_base_sensor_xyz_qxyzw"] = {t.x(), t.y(), t.z(), q.x(), q.y(), q.z(), q.w()};
  }
  if (!o.keyframes.empty()) input["keyframes"] = o.keyframes.string();
  if (o.map_bytes) input["map_bytes"] = *o.map_bytes;
  return input;
}

/// The run folder, staged: ground truth (at the scans and the scored stamps), the strategy's files (trajectories,
/// scans.csv, metrics), the comparison table, the run's metrics and, asked for, the report.
void write_score_folder(const ScoreOptions& o, const ScoreTruth& truth, const MatchedPoses& matched,
                        const RunScore& score, const std::vector<bool>& flagged, const std::vector<bool>& keyframe,
                        const io::RunMetrics& run) {
  io::StagedOutput staged(o.out, o.force, io::OutputKind::Folder, "run");
  const fs::path& tmp = staged.staging();
  std::vector<StampedPose> truth_all = truth.at_scans;
  for (const StampedPose& p : matched.truth)
    if (!exact_index(truth.at_scans, p.t)) truth_all.push_back(p);
  std::sort(truth_all.begin(), truth_all.end(), [](const StampedPose& a, const StampedPose& b) { return a.t < b.t; });
  io::write_file(tmp / "groundtruth_tum.txt", text_of(truth_all, false));
  const fs::path dir = tmp / run.strategies.front().name;
  fs::create_directories(dir);
  io::write_file(dir / "estimate_tum.txt", text_of(matched.estimate, false));
  io::write_file(dir / "estimate_kitti.txt", text_of(matched.estimate, true));
  io::write_file(dir / "groundtruth_kitti.txt", text_of(matched.truth, true));
  io::write_file(dir / "scans.csv", external_scans_csv(matched.estimate, flagged, keyframe, score.pose_errors));
  io::write_metrics(dir / "metrics.json", score.metrics);
  io::write_file(tmp / "comparison.md", comparison_table(run.strategies));
  io::write_metrics(tmp / "metrics.json", run);
  if (o.report) {
    ReportOptions report = o.report_options;
    if (truth.kind == "bag") report.scene_map = false;  // a bag carries no scene
    write_report(tmp, report);
  }
  staged.commit();
}

}  // namespace

io::RunMetrics score_external(const ScoreOptions& o) {
  if (o.frame != "sensor" && o.frame != "base")
    throw std::invalid_argument("--frame '" + o.frame + "': expected sensor or base");
  sim::check_output_dir(o.out, o.force, "run");  // fail before any work is done
  const auto wall_start = std::chrono::steady_clock::now();

  // the truth, the estimate (in the sensor frame), the keyframes
  const ScoreTruth truth = load_score_truth(o.input, o.truth_topic);
  std::vector<TimeNs> scan_stamps;
  for (const StampedPose& p : truth.at_scans) scan_stamps.push_back(p.t);
  const EstimateFile file = read_estimate(o.estimate, o.format, o.topic, scan_stamps);
  const std::string name = o.name.empty() ? o.estimate.stem().string() : o.name;
  if (name.empty() || name.find('/') != std::string::npos || name == "." || name == "..")
    throw std::invalid_argument("--name '" + name + "': expected a folder name");
  std::vector<TimeNs> keyframe_stamps;
  if (!o.keyframes.empty()) keyframe_stamps = read_keyframe_stamps(o.keyframes);

  // the estimate poses inside the truth's span, each with the truth at its stamp
  const MatchedPoses matched = match_with_truth(truth, file, o);

  // degenerate flags from the truth: a scene with a degenerate axis flags every pose (one stretch)
  const std::vector<bool> flagged(matched.estimate.size(), truth.degenerate_axis.has_value());
  AxisField axis;
  if (truth.degenerate_axis) axis = [a = *truth.degenerate_axis](const Vec3d&) { return a; };
  RunScore score =
      score_trajectory(matched.estimate, matched.truth, flagged, 0, truth.degenerate_axis ? &axis : nullptr);

  // what a system tells besides its trajectory: keyframes (each marks the nearest pose), map bytes
  const std::vector<bool> keyframe = keyframe_marks(matched.estimate, keyframe_stamps);
  add_external_facts(score.metrics, truth, matched.estimate.size(), keyframe_stamps, o);

  // the run's metrics: the input, failures
  io::RunMetrics run;
  run.scenario = truth.scenario;
  run.input = score_input(o, truth, file, matched, scan_stamps.size());
  if (score.frozen) run.failures.push_back(name + ": estimate frozen: it moved less than half the true path");
  run.strategies.push_back({name, score.metrics});
  run.path_length_m = score.metrics.path_length_m;
  run.wall_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall_start).count();

  write_score_folder(o, truth, matched, score, flagged, keyframe, run);
  return run;
}

}  // namespace kf::reports
