#pragma once
/// @file random.hpp
/// Counter-based random numbers (Random123's Philox4x64-10). Every draw is a pure function of
/// (seed, stream, a, b, c, draw index), so results never depend on thread count or scheduling.

#include <Random123/philox.h>

#include <cmath>
#include <cstdint>
#include <string_view>

namespace kf {

/// 64-bit FNV-1a of a stream name, usable at compile time: stream_id("range_noise").
constexpr std::uint64_t stream_id(std::string_view name) {
  std::uint64_t h = 1469598103934665603ull;
  for (char c : name) h = (h ^ static_cast<unsigned char>(c)) * 1099511628211ull;
  return h;
}

/// A short sequence of draws for one key, e.g. CounterRng(seed, stream_id("range_noise"), scan, column, row).
class CounterRng {
 public:
  CounterRng(std::uint64_t seed, std::uint64_t stream, std::uint64_t a = 0, std::uint64_t b = 0,
             std::uint64_t c = 0)
      : key_{{seed, stream}}, ctr_{{a, b, c, 0}} {}

  /// Next 64 uniformly distributed bits.
  std::uint64_t bits() {
    if (used_ == 4) refill();
    return block_.v[used_++];
  }
  /// Uniform in [0, 1), 53 bits.
  double uniform() { return static_cast<double>(bits() >> 11) * 0x1.0p-53; }
  /// Standard normal (Box-Muller on two uniforms).
  double normal() {
    const double u1 = 1.0 - uniform();  // (0, 1]
    const double u2 = uniform();
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * M_PI * u2);
  }

 private:
  void refill() {
    block_ = philox_(ctr_, key_);
    ++ctr_.v[3];
    used_ = 0;
  }
  r123::Philox4x64 philox_;
  r123::Philox4x64::key_type key_;
  r123::Philox4x64::ctr_type ctr_;
  r123::Philox4x64::ctr_type block_{};
  int used_ = 4;
};

}  // namespace kf
