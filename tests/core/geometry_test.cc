#include "core/geometry.h"

#include <cmath>
#include <limits>
#include <random>

#include <gtest/gtest.h>

namespace predrecon {
namespace {

// What FloorToCell promises: std::floor inside +-2^24, clamped to +-2^24
// beyond, NaN to -2^24.
int Reference(double x) {
  constexpr double kMax = 1 << 24;
  const double f = std::floor(x);
  if (f >= -kMax && f <= kMax) return static_cast<int>(f);
  return f > 0 ? static_cast<int>(kMax) : -static_cast<int>(kMax);
}

TEST(GeometryTest, FloorToCellIsFloorInRangeAndClampsOutside) {
  constexpr double kMax = 1 << 24;
  const double nan = std::numeric_limits<double>::quiet_NaN(), inf = std::numeric_limits<double>::infinity();
  std::vector<double> values = {0.0,   -0.0,        0.5,          -0.5,       1.0,         -1.0,
                                -2.5,  2.5,         -3.0,         3.0,        1e-300,      -1e-300,
                                kMax,  -kMax,       kMax + 0.5,   -kMax - 0.5, kMax - 0.5, -kMax + 0.5,
                                1e12,  -1e12,       inf,          -inf,       nan,         std::nextafter(-1.0, 0.0),
                                std::nextafter(1.0, 0.0), std::nextafter(-kMax, 0.0), std::nextafter(-kMax, -inf)};
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> wide(-3e7, 3e7), narrow(-4.0, 4.0);
  for (int i = 0; i < 20000; ++i) values.push_back(i % 2 ? wide(rng) : narrow(rng));
  for (double x : values) {
    const Eigen::Vector3i c = FloorToCell(Eigen::Vector3d(x, -x, x * 0.1));
    EXPECT_EQ(c.x(), Reference(x)) << x;
    EXPECT_EQ(c.y(), Reference(-x)) << -x;
    EXPECT_EQ(c.z(), Reference(x * 0.1)) << x * 0.1;
  }
  EXPECT_EQ(FloorToCell(Eigen::Vector3d(nan, -2.5, 7.99)), Eigen::Vector3i(-(1 << 24), -3, 7));
}

}  // namespace
}  // namespace predrecon
