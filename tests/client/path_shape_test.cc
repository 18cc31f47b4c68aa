#include "client/path_shape.h"

#include <cmath>

#include <gtest/gtest.h>

namespace predrecon::client {
namespace {

// Points on a circle of `radius` round `centre` from angle a0 to a1 (radians), every 0.01 rad, at height z.
void AddArc(const Eigen::Vector2d& centre, double radius, double a0, double a1, double z,
            std::vector<Eigen::Vector3d>* points) {
  const int steps = static_cast<int>(std::ceil(std::abs(a1 - a0) / 0.01));
  for (int i = 0; i <= steps; ++i) {
    const double a = a0 + (a1 - a0) * i / steps;
    points->emplace_back(centre.x() + radius * std::cos(a), centre.y() + radius * std::sin(a), z);
  }
}

TEST(PathShapeTest, AnOrbitIsTurnsRoundTheCentreWithoutReversals) {
  const Eigen::Vector2d centre(3, -2);
  std::vector<Eigen::Vector3d> points;
  AddArc(centre, 5.0, 0.0, 4 * M_PI, 6.0, &points);  // two turns, counter-clockwise
  const PathShape shape = MeasurePathShape(points, centre);
  EXPECT_NEAR(shape.turns, 2.0, 1e-6);
  EXPECT_NEAR(shape.net_turns, 2.0, 1e-6);
  EXPECT_EQ(shape.angular_reversals, 0);
  EXPECT_EQ(shape.vertical_reversals, 0);
  EXPECT_NEAR(shape.horizontal_m, 2 * 2 * M_PI * 5.0, 0.01);
  EXPECT_NEAR(shape.length_m, shape.horizontal_m, 1e-9);
  EXPECT_EQ(shape.climb_m, 0.0);
  EXPECT_EQ(shape.descent_m, 0.0);
}

TEST(PathShapeTest, GoingBackRoundTheBuildingCountsReversals) {
  const Eigen::Vector2d centre(0, 0);
  std::vector<Eigen::Vector3d> points;
  AddArc(centre, 5.0, 0.0, M_PI / 2, 4.0, &points);     // a quarter ...
  AddArc(centre, 5.0, M_PI / 2, 0.0, 4.0, &points);     // ... back ...
  AddArc(centre, 5.0, 0.0, -M_PI, 4.0, &points);        // ... and half a turn the other way
  AddArc(centre, 5.0, -M_PI, -M_PI + 1.0, 4.0, &points);  // 57 deg back: a reversal
  AddArc(centre, 5.0, -M_PI + 1.0, -M_PI + 0.7, 4.0, &points);  // 17 deg back: under the 30 deg threshold
  const PathShape shape = MeasurePathShape(points, centre);
  EXPECT_EQ(shape.angular_reversals, 2);
  EXPECT_NEAR(shape.turns, (0.5 * M_PI + 0.5 * M_PI + M_PI + 1.0 + 0.3) / (2 * M_PI), 1e-3);
  EXPECT_NEAR(shape.net_turns, (-M_PI + 0.7) / (2 * M_PI), 1e-3);
}

TEST(PathShapeTest, ClimbingUpAndDownCountsReversalsAboveTheThreshold) {
  std::vector<Eigen::Vector3d> points;
  const double heights[] = {2.0, 5.0, 4.6, 5.2, 2.0, 2.4, 6.0};  // 0.4 m and 0.4 m wiggles: no reversal
  for (double z : heights) points.emplace_back(10.0, 0.0, z);
  const PathShape shape = MeasurePathShape(points, Eigen::Vector2d(0, 0));
  EXPECT_EQ(shape.vertical_reversals, 2);  // up to 5.2, down to 2.0, up to 6.0
  EXPECT_NEAR(shape.climb_m, 3.0 + 0.6 + 0.4 + 3.6, 1e-9);
  EXPECT_NEAR(shape.descent_m, 0.4 + 3.2, 1e-9);
  EXPECT_NEAR(shape.length_m, shape.climb_m + shape.descent_m, 1e-9);
  EXPECT_EQ(shape.horizontal_m, 0.0);
  EXPECT_EQ(shape.turns, 0.0);
}

TEST(PathShapeTest, PointsOverTheCentreDoNotTurn) {
  std::vector<Eigen::Vector3d> points = {{-5, 0.1, 3}, {0, 0.1, 3}, {0.1, 0, 3}, {5, 0, 3}};
  const PathShape shape = MeasurePathShape(points, Eigen::Vector2d(0, 0));
  // Across the centre, from one side to the other: half a turn, and the two
  // points within 1 m of it are not followed.
  EXPECT_NEAR(std::abs(shape.net_turns), 0.5, 0.01);
  EXPECT_EQ(shape.angular_reversals, 0);
  EXPECT_TRUE(MeasurePathShape({}, Eigen::Vector2d(0, 0)).length_m == 0.0);
}

}  // namespace
}  // namespace predrecon::client
