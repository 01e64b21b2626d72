#include "kf/io/scan_folder.hpp"

#include <pcl/PCLPointCloud2.h>
#include <pcl/io/pcd_io.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <sstream>

namespace kf::io {
namespace fs = std::filesystem;
namespace {

/// Reads field @p f of point @p i as a double (float32 or float64).
double field_value(const pcl::PCLPointCloud2& cloud, const pcl::PCLPointField& f, std::size_t i) {
  const std::uint8_t* p = cloud.data.data() + i * cloud.point_step + f.offset;
  if (f.datatype == pcl::PCLPointField::FLOAT32) {
    float v;
    std::memcpy(&v, p, 4);
    return v;
  }
  double v;
  std::memcpy(&v, p, 8);
  return v;
}

/// A TUM time stamp "sec[.frac]" as exact nanoseconds (a double would lose them at epoch times); false if it is
/// not a non-negative decimal number.
bool parse_stamp(const std::string& text, TimeNs& t) {
  const std::size_t dot = text.find('.');
  const std::string whole = text.substr(0, dot), frac = dot == std::string::npos ? "" : text.substr(dot + 1);
  if (whole.empty() || whole.size() > 10 || frac.size() > 18) return false;
  if (whole.find_first_not_of("0123456789") != std::string::npos) return false;
  if (frac.find_first_not_of("0123456789") != std::string::npos) return false;
  TimeNs ns = 0;
  for (std::size_t i = 0; i < 9; ++i) ns = ns * 10 + (i < frac.size() ? frac[i] - '0' : 0);
  t = std::stoll(whole) * kNsPerSec + ns;
  return true;
}

}  // namespace

std::vector<fs::path> list_scans(const fs::path& dir) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) throw InputError(dir.string() + ": not a folder");
  const fs::path where = fs::is_directory(dir / "scans", ec) ? dir / "scans" : dir;
  std::vector<fs::path> files;
  for (fs::directory_iterator it(where, ec), end; !ec && it != end; it.increment(ec))
    if (it->path().extension() == ".pcd" && it->is_regular_file()) files.push_back(it->path());
  if (ec) throw InputError(where.string() + ": cannot list: " + ec.message());
  std::sort(files.begin(), files.end());
  return files;
}

namespace {

constexpr double kMaxPcdBytes = 1024.0 * 1024 * 1024;

/// SIZE . COUNT x WIDTH x HEIGHT of a PCD header's text, in double so a crafted header cannot wrap.
double declared_pcd_bytes(const std::string& header) {
  std::vector<double> size, count;
  double width = 0.0, height = 1.0;
  std::istringstream lines(header);
  std::string line;
  while (std::getline(lines, line)) {
    std::istringstream words(line);
    std::string key;
    words >> key;
    double v = 0.0;
    if (key == "SIZE") while (words >> v) size.push_back(v);
    else if (key == "COUNT") while (words >> v) count.push_back(v);
    else if (key == "WIDTH") words >> width;
    else if (key == "HEIGHT") words >> height;
  }
  double step = 0.0;
  for (std::size_t i = 0; i < size.size(); ++i) step += size[i] * (i < count.size() ? count[i] : 1.0);
  return step * width * height;
}

}  // namespace

std::vector<Vec3d> read_pcd_points(const fs::path& file) {
  // PCL's reader crashes on some files that are not PCDs at all: check the header's FIELDS, POINTS and DATA first
  {
    std::ifstream in(file, std::ios::binary);
    if (!in) throw InputError(file.string() + ": cannot open");
    std::string head(8192, '\0');
    in.read(head.data(), static_cast<std::streamsize>(head.size()));
    head.resize(static_cast<std::size_t>(in.gcount()));
    const std::size_t data = head.find("\nDATA ");
    if (head.find("FIELDS ") == std::string::npos || head.find("\nPOINTS ") == std::string::npos ||
        data == std::string::npos)
      throw InputError(file.string() + ": not a PCD file (no FIELDS, POINTS and DATA lines in its header)");
    // the declared size before PCL allocates it: a crafted COUNT or WIDTH must not end in std::bad_alloc
    const double declared = declared_pcd_bytes(head.substr(0, data));
    if (declared > kMaxPcdBytes)
      throw InputError(file.string() + ": its header declares " + std::to_string(static_cast<long long>(declared)) +
                       " bytes of points (SIZE x COUNT x WIDTH x HEIGHT), more than 1 GiB: not a scan");
  }
  pcl::PCLPointCloud2 cloud;
  pcl::PCDReader reader;
  try {
    if (reader.read(file.string(), cloud) < 0) throw InputError(file.string() + ": cannot read as PCD");
  } catch (const std::bad_alloc&) {
    throw InputError(file.string() + ": PCD header sizes do not fit in memory (SIZE, COUNT, WIDTH, HEIGHT)");
  } catch (const std::length_error&) {
    throw InputError(file.string() + ": PCD header sizes are out of range (SIZE, COUNT, WIDTH, HEIGHT)");
  }
  const pcl::PCLPointField* xyz[3] = {nullptr, nullptr, nullptr};
  for (const pcl::PCLPointField& f : cloud.fields)
    for (int a = 0; a < 3; ++a)
      if (f.name == std::string(1, static_cast<char>('x' + a))) xyz[a] = &f;
  for (int a = 0; a < 3; ++a) {
    if (!xyz[a])
      throw InputError(file.string() + ": no field '" + std::string(1, static_cast<char>('x' + a)) + "' (need x y z)");
    if (xyz[a]->datatype != pcl::PCLPointField::FLOAT32 && xyz[a]->datatype != pcl::PCLPointField::FLOAT64)
      throw InputError(file.string() + ": field '" + xyz[a]->name + "' is not float32 or float64");
  }
  const std::size_t n = static_cast<std::size_t>(cloud.width) * cloud.height;
  if (cloud.data.size() < n * cloud.point_step) throw InputError(file.string() + ": truncated point data");
  std::vector<Vec3d> points;
  points.reserve(n);
  for (std::size_t i = 0; i < n; ++i) {
    const Vec3d p(field_value(cloud, *xyz[0], i), field_value(cloud, *xyz[1], i), field_value(cloud, *xyz[2], i));
    if (!p.allFinite() || (p.x() == 0.0 && p.y() == 0.0 && p.z() == 0.0)) continue;  // no return
    points.push_back(p);
  }
  return points;
}

std::vector<StampedPose> read_tum(const fs::path& file) {
  std::ifstream in(file);
  if (!in) throw InputError(file.string() + ": cannot open");
  std::vector<StampedPose> poses;
  std::string line;
  for (int number = 1; std::getline(in, line); ++number) {
    const std::size_t first = line.find_first_not_of(" \t\r");
    if (first == std::string::npos || line[first] == '#') continue;
    std::istringstream words(line);
    std::string stamp;
    double v[7];
    words >> stamp;
    int got = 0;
    while (got < 7 && words >> v[got]) ++got;
    std::string extra;
    const std::string where = file.string() + ":" + std::to_string(number) + ": ";
    StampedPose pose;
    if (!parse_stamp(stamp, pose.t) || got != 7 || (words >> extra))
      throw InputError(where + "expected 't tx ty tz qx qy qz qw' (8 numbers, t >= 0 in seconds), got '" + line + "'");
    const Eigen::Quaterniond q(v[6], v[3], v[4], v[5]);
    if (!std::isfinite(q.norm()) || q.norm() < 1e-6 || !Vec3d(v[0], v[1], v[2]).allFinite())
      throw InputError(where + "non-finite values or a zero quaternion");
    if (!poses.empty() && pose.t < poses.back().t) throw InputError(where + "time stamp goes backwards");
    pose.T = Iso3d::Identity();
    pose.T.linear() = q.normalized().toRotationMatrix();
    pose.T.translation() = Vec3d(v[0], v[1], v[2]);
    poses.push_back(pose);
  }
  if (in.bad()) throw InputError(file.string() + ": read error");
  return poses;
}

std::string pcd_xyz_bytes(const std::vector<Vec3d>& points) {
  const std::string n = std::to_string(points.size());
  std::string out = "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\n"
                    "COUNT 1 1 1\nWIDTH ";
  out.append(n).append("\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS ").append(n).append("\nDATA binary\n");
  const std::size_t header = out.size();
  out.resize(header + 12 * points.size());
  char* p = out.data() + header;
  for (const Vec3d& q : points)
    for (int a = 0; a < 3; ++a, p += 4) {
      const auto f = static_cast<float>(q[a]);
      std::memcpy(p, &f, 4);
    }
  return out;
}

}  // namespace kf::io
