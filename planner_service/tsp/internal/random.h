// A small, portable pseudo-random generator for the ATSP solver (SplitMix64).
// The standard library's distributions differ between implementations, so the
// solver draws through this to give the same tours for the same seed
// everywhere. Not for cryptography.
#pragma once

#include <cstdint>

namespace predrecon::planner::internal {

class SplitMix64 {
 public:
  explicit SplitMix64(uint64_t seed) : state_(seed) {}

  uint64_t Next() {
    uint64_t z = (state_ += 0x9e3779b97f4a7c15ULL);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return z ^ (z >> 31);
  }

  // Uniform in [0, bound); bound > 0. (Lemire's multiply-shift; the tiny bias
  // for bounds far below 2^64 does not matter here.)
  uint32_t Uniform(uint32_t bound) {
    return static_cast<uint32_t>((static_cast<unsigned __int128>(Next()) * bound) >> 64);
  }

  // Uniform in [0, 1).
  double UniformDouble() { return static_cast<double>(Next() >> 11) * 0x1.0p-53; }

 private:
  uint64_t state_;
};

}  // namespace predrecon::planner::internal
