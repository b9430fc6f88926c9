// Counts heap allocations of the benchmark binary: heap_counter.cpp replaces every global
// operator new/delete with versions that count before forwarding to malloc/free.
#pragma once

#include <cstdint>

#include <benchmark/benchmark.h>

namespace backstep::bench {

/// Global operator new calls (all variants) since the program started.
std::uint64_t heap_allocations();

/// counters["heap_allocs_per_step"]: operator new calls per iteration since `before` was read
/// (just before the timing loop).
inline void report_heap_allocations_per_step(benchmark::State& state, std::uint64_t before) {
  const double iterations = static_cast<double>(state.iterations());
  state.counters["heap_allocs_per_step"] =
      iterations > 0 ? static_cast<double>(heap_allocations() - before) / iterations : 0.0;
}

}  // namespace backstep::bench
