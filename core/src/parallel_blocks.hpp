#pragma once
// parallel_blocks.hpp (private to kf_core): the one loop driver for per-point work.
//
// Items are cut into fixed contiguous blocks whose size does not depend on the thread count. Each block is
// processed serially into its own partial result, and partial results are added in block order. So the sum is
// bit-identical for any number of threads; only the block size changes the rounding.

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/partitioner.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <cstddef>
#include <thread>
#include <vector>

namespace kf::detail {

/// Number of worker threads to use: @p requested <= 0 means all hardware threads.
inline int resolve_threads(int requested) {
  if (requested > 0) return requested;
  const unsigned hw = std::thread::hardware_concurrency();
  return hw == 0 ? 1 : static_cast<int>(hw);
}

/// Calls fn(block, begin, end) once for every block of @p block_size items in [0, n), on up to @p num_threads
/// threads (oneTBB tasks, one per block); fn must only write to per-block or per-item storage.
template <class Fn>
void for_each_block(std::size_t n, std::size_t block_size, int num_threads, Fn&& fn) {
  block_size = std::max<std::size_t>(block_size, 1);
  const std::size_t num_blocks = (n + block_size - 1) / block_size;
  const std::size_t workers = std::min<std::size_t>(static_cast<std::size_t>(resolve_threads(num_threads)),
                                                    num_blocks);
  // serial driver
  if (workers <= 1) {
    for (std::size_t b = 0; b < num_blocks; ++b) fn(b, b * block_size, std::min(n, (b + 1) * block_size));
    return;
  }
  // parallel driver: same blocks, any order, on oneTBB's persistent workers (an arena of at most `workers`
  // threads), so a call starts no thread (GICP makes one call per iteration). simple_partitioner: one task per
  // block, so a block is never split
  tbb::task_arena arena(static_cast<int>(workers));
  arena.execute([&] {
    tbb::parallel_for(
        tbb::blocked_range<std::size_t>(0, num_blocks, 1),
        [&](const tbb::blocked_range<std::size_t>& r) {
          for (std::size_t b = r.begin(); b != r.end(); ++b) fn(b, b * block_size, std::min(n, (b + 1) * block_size));
        },
        tbb::simple_partitioner());
  });
}

/// Deterministic reduction: acc(i, partial) adds item i into the block's partial result (value-initialised Acc);
/// partials are then summed with Acc::operator+= in block order.
template <class Acc, class AddFn>
Acc reduce_blocks(std::size_t n, std::size_t block_size, int num_threads, AddFn&& add) {
  block_size = std::max<std::size_t>(block_size, 1);
  std::vector<Acc> partial((n + block_size - 1) / block_size);
  for_each_block(n, block_size, num_threads, [&](std::size_t b, std::size_t begin, std::size_t end) {
    Acc acc{};
    for (std::size_t i = begin; i < end; ++i) add(i, acc);
    partial[b] = acc;
  });
  Acc total{};
  for (const Acc& p : partial) total += p;
  return total;
}

}  // namespace kf::detail
