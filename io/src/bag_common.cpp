// The parts of bag.hpp that need no ROS library: pose <-> quaternion, TF lookups.
#include <deque>
#include <map>

#include "kf/io/bag.hpp"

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

}  // namespace kf::io
