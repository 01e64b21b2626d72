// Parse kfsim metadata.json with Ouster SDK (0.10.0) ouster_client, build a
// LidarScan for the profile, and compare SDK xyz against the PCD's xyz.
// Built and run by run.sh (beside the project, never inside it). Exits 1 when the
// SDK's points from the PCD's range (and range2) differ from the PCD's x y z (x2 y2 z2)
// by more than 1e-4 m, or returns and NaNs do not line up (layout A: the PCD is
// destaggered, in the sensor frame; A' and B are printed to show they do not fit).
#include <ouster/lidar_scan.h>
#include <ouster/types.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <iostream>
#include <map>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

using namespace ouster;
using namespace ouster::sensor;

struct Pcd {
    size_t w = 0, h = 0, stride = 0;
    std::map<std::string, std::pair<size_t, int>> fields;  // name -> offset,size
    std::vector<char> data;
    bool has(const std::string& n) const { return fields.count(n) != 0; }
    template <typename T>
    T get(size_t idx, const std::string& n) const {
        auto f = fields.at(n);
        if ((int)sizeof(T) != f.second) throw std::runtime_error("size mismatch " + n);
        T v;
        std::memcpy(&v, data.data() + idx * stride + f.first, sizeof(T));
        return v;
    }
};

static Pcd read_pcd(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw std::runtime_error("cannot open " + path);
    Pcd p;
    std::vector<std::string> names;
    std::vector<int> sizes;
    std::string line;
    while (std::getline(in, line)) {
        std::istringstream ss(line);
        std::string key;
        ss >> key;
        if (key == "FIELDS") {
            std::string n;
            while (ss >> n) names.push_back(n);
        } else if (key == "SIZE") {
            int s;
            while (ss >> s) sizes.push_back(s);
        } else if (key == "WIDTH") {
            ss >> p.w;
        } else if (key == "HEIGHT") {
            ss >> p.h;
        } else if (key == "DATA") {
            std::string kind;
            ss >> kind;
            if (kind != "binary") throw std::runtime_error("not binary pcd");
            break;
        }
    }
    size_t off = 0;
    for (size_t i = 0; i < names.size(); i++) {
        p.fields[names[i]] = {off, sizes[i]};
        off += sizes[i];
    }
    p.stride = off;
    p.data.resize(p.stride * p.w * p.h);
    in.read(p.data.data(), p.data.size());
    if ((size_t)in.gcount() != p.data.size())
        throw std::runtime_error("short pcd read");
    return p;
}

struct Stat {
    double max = 0, sum = 0;
    size_t n = 0, nan_mismatch = 0;
};

// Compare SDK points (staggered order, i = row*w + measurement col) to PCD
// xyz at (row, c). If destaggered_pcd, PCD col c holds measurement col
// (c - shift[row]) mod w.
static Stat compare(const LidarScan::Points& pts, const img_t<uint32_t>& rng_pcd,
                    const Pcd& pcd, const std::string& xs, const std::string& ys,
                    const std::string& zs, const std::vector<int>& shift,
                    bool destaggered_pcd) {
    Stat s;
    const size_t w = pcd.w, h = pcd.h;
    for (size_t r = 0; r < h; r++) {
        for (size_t c = 0; c < w; c++) {
            size_t idx = r * w + c;
            float x = pcd.get<float>(idx, xs), y = pcd.get<float>(idx, ys),
                  z = pcd.get<float>(idx, zs);
            bool ret = rng_pcd(r, c) != 0;
            bool fin = std::isfinite(x) && std::isfinite(y) && std::isfinite(z);
            if (ret != fin) s.nan_mismatch++;
            if (!ret || !fin) continue;
            size_t mc = c;
            if (destaggered_pcd)
                mc = (size_t)((((int)c - shift[r]) % (int)w + (int)w) % (int)w);
            size_t si = r * w + mc;
            double dx = pts(si, 0) - x, dy = pts(si, 1) - y, dz = pts(si, 2) - z;
            double d = std::sqrt(dx * dx + dy * dy + dz * dz);
            s.max = std::max(s.max, d);
            s.sum += d;
            s.n++;
        }
    }
    return s;
}

static void print_stat(const std::string& label, const Stat& s) {
    std::cout << "  " << label << ": pixels=" << s.n << " max|d|="
              << s.max << " m mean|d|=" << (s.n ? s.sum / s.n : 0.0)
              << " m  (return/NaN mismatches: " << s.nan_mismatch << ")\n";
}

static void run(const std::string& label, const std::string& meta_path,
                const std::string& pcd_path) {
    std::cout << "==== " << label << " ====\n";
    std::cout << "metadata: " << meta_path << "\n";
    sensor_info info = metadata_from_json(meta_path);  // SDK parser, validation on
    Eigen::IOFormat fmt(Eigen::StreamPrecision, 0, " ", "\n", "    [", "]");
    std::cout << "prod_line: " << info.prod_line << "\n";
    std::cout << "lidar mode: " << to_string(info.mode) << "\n";
    std::cout << "format.udp_profile_lidar: "
              << to_string(info.format.udp_profile_lidar) << "\n";
    std::cout << "format.udp_profile_imu: "
              << to_string(info.format.udp_profile_imu) << "\n";
    std::cout << "columns_per_frame: " << info.format.columns_per_frame << "\n";
    std::cout << "pixels_per_column: " << info.format.pixels_per_column << "\n";
    std::cout << "columns_per_packet: " << info.format.columns_per_packet << "\n";
    std::cout << "fps: " << info.format.fps << "\n";
    std::cout << "column_window: [" << info.format.column_window.first << ", "
              << info.format.column_window.second << "]\n";
    std::cout << "pixel_shift_by_row[0..3]: ";
    for (size_t i = 0; i < 4 && i < info.format.pixel_shift_by_row.size(); i++)
        std::cout << info.format.pixel_shift_by_row[i] << " ";
    std::cout << "(n=" << info.format.pixel_shift_by_row.size() << ")\n";
    std::cout << "return order: (not present in this SDK release's sensor_info/"
                 "sensor_config)\n";
    std::cout << "beam count: altitude=" << info.beam_altitude_angles.size()
              << " azimuth=" << info.beam_azimuth_angles.size() << "\n";
    std::cout << "first beam altitude/azimuth (deg): "
              << info.beam_altitude_angles.at(0) << " / "
              << info.beam_azimuth_angles.at(0) << "\n";
    std::cout << "lidar_origin_to_beam_origin_mm: "
              << info.lidar_origin_to_beam_origin_mm << "\n";
    std::cout << "beam_to_lidar_transform:\n"
              << info.beam_to_lidar_transform.format(fmt) << "\n";
    std::cout << "lidar_to_sensor_transform:\n"
              << info.lidar_to_sensor_transform.format(fmt) << "\n";
    std::cout << "imu_to_sensor_transform:\n"
              << info.imu_to_sensor_transform.format(fmt) << "\n";
    std::cout << "sn / fw_rev / init_id: " << info.sn << " / " << info.fw_rev
              << " / " << info.init_id << "\n";

    const size_t w = info.format.columns_per_frame,
                 h = info.format.pixels_per_column;
    LidarScan scan(w, h, info.format.udp_profile_lidar);
    std::cout << "LidarScan(" << w << ", " << h << ", "
              << to_string(info.format.udp_profile_lidar) << ") fields:";
    bool has_range2 = false;
    for (auto it = scan.begin(); it != scan.end(); ++it) {
        std::cout << " " << to_string(it->first) << "(" << to_string(it->second)
                  << ")";
        if (it->first == ChanField::RANGE2) has_range2 = true;
    }
    std::cout << "\nhas RANGE2: " << (has_range2 ? "yes" : "no") << "\n";

    // ---- xyz comparison ----
    Pcd pcd = read_pcd(pcd_path);
    std::cout << "pcd: " << pcd_path << " " << pcd.w << "x" << pcd.h
              << " stride=" << pcd.stride << " bytes\n";
    if (pcd.w != w || pcd.h != h) throw std::runtime_error("pcd dims mismatch");
    const auto& shift = info.format.pixel_shift_by_row;

    auto load_range = [&](const std::string& name) {
        img_t<uint32_t> r(h, w);
        for (size_t i = 0; i < h; i++)
            for (size_t j = 0; j < w; j++) r(i, j) = pcd.get<uint32_t>(i * w + j, name);
        return r;
    };
    XYZLut lut_sensor = make_xyz_lut(info);  // sensor frame (uses lidar_to_sensor)
    XYZLut lut_lidar = make_xyz_lut(w, h, range_unit, info.beam_to_lidar_transform,
                                    mat4d::Identity(), info.beam_azimuth_angles,
                                    info.beam_altitude_angles);  // lidar frame

    struct Ret { const char *rng, *x, *y, *z; ChanField f; };
    std::vector<Ret> rets = {{"range", "x", "y", "z", ChanField::RANGE}};
    if (has_range2 && pcd.has("range2"))
        rets.push_back({"range2", "x2", "y2", "z2", ChanField::RANGE2});
    for (auto& rt : rets) {
        img_t<uint32_t> rng_pcd = load_range(rt.rng);  // as stored in pcd
        // Hypothesis A: pcd is destaggered -> stagger it back for the SDK.
        img_t<uint32_t> rng_stag = stagger<uint32_t>(rng_pcd, shift);
        scan.field<uint32_t>(rt.f) = rng_stag;
        LidarScan::Points pA, pA_lidar, pB;
        if (rt.f == ChanField::RANGE) {
            pA = cartesian(scan, lut_sensor);  // cartesian(LidarScan) uses RANGE
        } else {
            pA = cartesian(scan.field<uint32_t>(rt.f), lut_sensor);
        }
        pA_lidar = cartesian(rng_stag, lut_lidar);
        // Hypothesis B: pcd is staggered (used as-is).
        pB = cartesian(rng_pcd, lut_sensor);
        std::cout << "xyz " << rt.rng << " vs pcd " << rt.x << rt.y << rt.z
                  << " (" << (rt.f == ChanField::RANGE ? "cartesian(LidarScan)" : "cartesian(RANGE2 img)")
                  << "):\n";
        const Stat sA = compare(pA, rng_pcd, pcd, rt.x, rt.y, rt.z, shift, true);
        print_stat("A: pcd destaggered, SDK sensor frame", sA);
        if (sA.max > 1e-4 || sA.nan_mismatch != 0 || sA.n == 0)
            throw std::runtime_error(std::string(rt.rng) + ": SDK points differ from the PCD's");
        print_stat("A': pcd destaggered, SDK lidar frame ", compare(pA_lidar, rng_pcd, pcd, rt.x, rt.y, rt.z, shift, true));
        print_stat("B: pcd staggered,   SDK sensor frame", compare(pB, rng_pcd, pcd, rt.x, rt.y, rt.z, shift, false));
        // sample pixels
        for (size_t idx : {size_t(0) * w + 0, size_t(64) * w + 512, size_t(127) * w + 1000, size_t(10) * w + 100}) {
            size_t r = idx / w, c = idx % w;
            if (rng_pcd(r, c) == 0) { std::cout << "    px(" << r << "," << c << ") no return\n"; continue; }
            size_t mc = (size_t)((((int)c - shift[r]) % (int)w + (int)w) % (int)w);
            size_t si = r * w + mc;
            std::cout << "    px(" << r << "," << c << ") range=" << rng_pcd(r, c)
                      << "mm pcd=(" << pcd.get<float>(idx, rt.x) << ", " << pcd.get<float>(idx, rt.y) << ", " << pcd.get<float>(idx, rt.z)
                      << ") sdk=(" << pA(si, 0) << ", " << pA(si, 1) << ", " << pA(si, 2) << ")\n";
        }
    }
    std::cout << "\n";
}

int main(int argc, char** argv) {
    if (argc < 3 || (argc - 1) % 3 != 0) {
        std::cerr << "usage: " << argv[0] << " label metadata.json scan.pcd [...]\n";
        return 2;
    }
    int rc = 0;
    for (int i = 1; i + 2 < argc; i += 3) {
        try {
            run(argv[i], argv[i + 1], argv[i + 2]);
        } catch (const std::exception& e) {
            std::cout << "ERROR (" << argv[i] << "): " << e.what() << "\n\n";
            rc = 1;
        }
    }
    return rc;
}
