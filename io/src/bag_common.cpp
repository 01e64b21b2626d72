// The parts of bag.hpp that need no ROS library: pose <-> quaternion, TF lookups, path checks.
#include <algorithm>
#include <deque>
#include <map>

#include "kf/io/bag.hpp"
#include "kf/io/output.hpp"

namespace kf::io {

Eigen::Vector4d quaternion_of(const Iso3d& T) {
  const Eigen::Quaterniond q = Eigen::Quaterniond(T.linear()).normalized();
  return {q.x(), q.y(), q.z(), q.w()};
}

Iso3d pose_from_quaternion(const Vec3d& translation, const Eigen::Vector4d& xyzw) {
  Iso3d T = Iso3d::Identity();
  T.linear() = Eigen::Quaterniond(xyzw[3], xyzw[0], xyzw[1], xyzw[2]).normalized().toRotationMatrix();
  T.translation() = translation;
  return T;
}

Iso3d as_written_to_bag(const Iso3d& T) { return pose_from_quaternion(T.translation(), quaternion_of(T)); }

bool find_transform(const std::vector<BagTransform>& transforms, const std::string& a, const std::string& b,
                    Iso3d& T_a_b) {
  // breadth-first from a over edges in both directions, carrying T_a_frame
  std::map<std::string, Iso3d> T_a;
  T_a.emplace(a, Iso3d::Identity());
  std::deque<std::string> queue{a};
  while (!queue.empty()) {
    const std::string frame = queue.front();
    queue.pop_front();
    if (frame == b) {
      T_a_b = T_a.at(b);
      return true;
    }
    for (const BagTransform& e : transforms) {
      const bool forward = e.parent == frame, backward = e.child == frame;
      if (!forward && !backward) continue;
      const std::string& next = forward ? e.child : e.parent;
      if (T_a.count(next) != 0) continue;
      T_a.emplace(next, T_a.at(frame) * (forward ? e.T_parent_child : e.T_parent_child.inverse()));
      queue.push_back(next);
    }
  }
  return false;
}

namespace {

/// @p p absolute and lexically normal, without a trailing separator, symbolic links resolved where it exists.
std::filesystem::path comparable(const std::filesystem::path& p) {
  std::error_code ec;
  std::filesystem::path a = std::filesystem::absolute(p, ec).lexically_normal();
  if (ec) a = p.lexically_normal();
  const std::filesystem::path resolved = std::filesystem::weakly_canonical(a, ec);
  if (!ec) a = resolved;
  if (!a.has_filename() && a.has_relative_path()) a = a.parent_path();
  return a;
}

/// True when @p inner is @p outer or lies inside it (component by component).
bool is_within(const std::filesystem::path& inner, const std::filesystem::path& outer) {
  const auto in_end = inner.end(), out_end = outer.end();
  return std::mismatch(outer.begin(), out_end, inner.begin(), in_end).first == out_end;
}

}  // namespace

void check_bag_and_folder_apart(const std::filesystem::path& bag, const std::filesystem::path& folder,
                                const std::string& folder_role) {
  if (bag.empty() || folder.empty()) return;
  const std::filesystem::path b = comparable(bag), f = comparable(folder);
  const std::string names = "--bag " + bag.string() + " and --out " + folder.string();
  if (b == f)
    throw OutputError(names + " are one path (" + b.string() + "): the " + folder_role +
                      " and the bag need names of their own");
  if (is_within(b, f))
    throw OutputError(names + ": the bag lies inside the " + folder_role + " (" + f.string() +
                      "), which is written whole and replaces what is there; give the bag a path outside it");
  if (is_within(f, b))
    throw OutputError(names + ": the " + folder_role + " lies inside the bag's path (" + b.string() +
                      "); give them paths of their own");
}

}  // namespace kf::io
