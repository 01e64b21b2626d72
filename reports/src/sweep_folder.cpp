// The files and names of a sweep folder (sweep_parts.hpp), shared by expansion, executors and collect.
#include <cctype>
#include <cstdio>
#include <fstream>
#include <sstream>

#include "kf/io/output.hpp"
#include "sweep_parts.hpp"

namespace kf::reports::sweep_parts {
namespace fs = std::filesystem;

std::string read_text(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) throw SweepError(file.string() + ": cannot open");
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

nlohmann::json read_json_file(const fs::path& file) {
  try {
    return nlohmann::json::parse(read_text(file));
  } catch (const nlohmann::json::exception& e) {
    throw SweepError(file.string() + ": not valid JSON: " + e.what());
  }
}

void stage_sweep_file(const fs::path& file, const std::function<void(const fs::path&)>& write) {
  // no marker asked of the file: the folder is a sweep folder (new, empty or holding this sweep's plan.json,
  // checked by prepare_folder and load_plan before anything is written in it), so every file in it is the
  // sweep's own; several (status.json, sweep.json) hold nothing in their first bytes that could mark them
  io::StagedOutput staged(file, true, io::OutputKind::File, "");
  write(staged.staging());
  staged.commit();
}

void write_sweep_file(const fs::path& file, const std::string& text) {
  stage_sweep_file(file, [&](const fs::path& staging) { io::write_file(staging, text); });
}

nlohmann::json load_plan(const fs::path& dir) {
  const fs::path file = dir / "plan.json";
  if (!fs::is_regular_file(file))
    throw SweepError(dir.string() + ": not a sweep folder (no plan.json; kfsim sweep SWEEP.yaml --out DIR makes one)");
  nlohmann::json plan = read_json_file(file);
  if (!plan.is_object() || plan.value("format", "") != kPlanFormat)
    throw SweepError(file.string() + ": expected format " + kPlanFormat);
  return plan;
}

std::string run_folder(int index) {
  char buf[16];
  std::snprintf(buf, sizeof(buf), "%04d", index);
  return buf;
}

bool run_done(const fs::path& dir, int index) {
  return fs::is_regular_file(dir / "runs" / run_folder(index) / "run" / "metrics.json");
}

std::string file_slug(const std::string& text) {
  std::string out;
  for (char c : text) out += (std::isalnum(static_cast<unsigned char>(c)) || c == '-') ? c : '_';
  return out;
}

std::string short_field(const std::string& field) {
  const auto dot = field.rfind('.');
  return dot == std::string::npos ? field : field.substr(dot + 1);
}

std::string run_label(const nlohmann::json& plan, const nlohmann::json& run) {
  std::string label;
  for (std::size_t k = 0; k < plan["axes"].size(); ++k)
    label += short_field(plan["axes"][k]["field"].get<std::string>()) + "=" +
             plan["axes"][k]["labels"][run["values"][k].get<int>()].get<std::string>() + " ";
  return label + "seed=" + std::to_string(run["seed"].get<std::uint64_t>());
}

std::string cell_label(const nlohmann::json& plan, const std::vector<int>& cell) {
  std::string label;
  for (std::size_t k = 0; k < cell.size(); ++k)
    label += (label.empty() ? "" : ", ") + short_field(plan["axes"][k]["field"].get<std::string>()) + "=" +
             plan["axes"][k]["labels"][cell[k]].get<std::string>();
  return label.empty() ? "all" : label;
}

}  // namespace kf::reports::sweep_parts
