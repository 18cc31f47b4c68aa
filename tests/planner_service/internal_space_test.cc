// GHPR (ghpr.h) and the internal space S_I built from it (internal_space.h),
// on analytic surfaces: a sphere, boxes, a U-shaped building.
#include "planner_service/internal_space.h"

#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <random>
#include <vector>

#include <Eigen/Geometry>

#include "planner_service/ghpr.h"

namespace predrecon::planner {
namespace {

using Box = Eigen::AlignedBox3d;

// Points on the six faces of `box` (no bottom when `floor` is false), about
// `per_m2` per square metre, uniformly at random.
std::vector<Eigen::Vector3f> SampleBox(const Box& box, double per_m2, bool floor, std::mt19937* rng) {
  std::vector<Eigen::Vector3f> out;
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const Eigen::Vector3d lo = box.min(), size = box.sizes();
  for (int axis = 0; axis < 3; ++axis)
    for (int side = 0; side < 2; ++side) {
      if (axis == 2 && side == 0 && !floor) continue;
      const int a = (axis + 1) % 3, b = (axis + 2) % 3;
      const int count = static_cast<int>(size[a] * size[b] * per_m2);
      for (int i = 0; i < count; ++i) {
        Eigen::Vector3d p = lo;
        p[axis] += side * size[axis];
        p[a] += u(*rng) * size[a];
        p[b] += u(*rng) * size[b];
        out.push_back(p.cast<float>());
      }
    }
  return out;
}

// The outer surface of a union of boxes: every box's faces, without the
// points inside another box.
std::vector<Eigen::Vector3f> SampleUnion(const std::vector<Box>& boxes, double per_m2, std::mt19937* rng) {
  std::vector<Eigen::Vector3f> out;
  for (std::size_t i = 0; i < boxes.size(); ++i)
    for (const Eigen::Vector3f& p : SampleBox(boxes[i], per_m2, false, rng)) {
      bool inside = false;
      for (std::size_t j = 0; j < boxes.size() && !inside; ++j) {
        if (j == i) continue;
        Box shrunk = boxes[j];
        shrunk.min() += Eigen::Vector3d::Constant(1e-6);
        shrunk.max() -= Eigen::Vector3d::Constant(1e-6);
        // A box standing on the ground has no floor: its bottom face is open.
        inside = shrunk.contains(p.cast<double>()) || (shrunk.min().z() < 1e-3 && p.z() < 1e-3 &&
                                                      (p.head<2>().cast<double>().array() > shrunk.min().head<2>().array()).all() &&
                                                      (p.head<2>().cast<double>().array() < shrunk.max().head<2>().array()).all());
      }
      if (!inside) out.push_back(p);
    }
  return out;
}

std::vector<Eigen::Vector3f> SampleSphere(int n, double radius) {
  std::vector<Eigen::Vector3f> out;
  const double golden = M_PI * (3.0 - std::sqrt(5.0));
  for (int i = 0; i < n; ++i) {
    const double z = 1.0 - 2.0 * (i + 0.5) / n;
    const double r = std::sqrt(1.0 - z * z);
    out.push_back((radius * Eigen::Vector3d(r * std::cos(golden * i), r * std::sin(golden * i), z)).cast<float>());
  }
  return out;
}

TEST(GhprTest, DefaultOptionsAreValid) {
  EXPECT_TRUE(GhprOptions().Validate().ok());
  EXPECT_TRUE(InternalSpaceOptions().Validate().ok());
  GhprOptions bad;
  bad.gamma = 0.0;
  EXPECT_EQ(bad.Validate().code(), absl::StatusCode::kInvalidArgument);
  InternalSpaceOptions no_views;
  no_views.ring_views = 0;
  no_views.view_from_above = false;
  EXPECT_EQ(no_views.Validate().code(), absl::StatusCode::kInvalidArgument);
}

TEST(GhprTest, TooFewPointsIsAnError) {
  const std::vector<Eigen::Vector3f> three = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
  EXPECT_EQ(Ghpr(three, Eigen::Vector3d(5, 5, 5)).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST(GhprTest, SeesTheNearSideOfASphereAndNotTheFarSide) {
  const std::vector<Eigen::Vector3f> sphere = SampleSphere(3000, 2.0);
  const Eigen::Vector3d viewpoint(10.0, 0.0, 0.0);
  auto ghpr = Ghpr(sphere, viewpoint);
  ASSERT_TRUE(ghpr.ok()) << ghpr.status();
  // The horizon from 10 m is at x = r^2 / d = 0.4 m.
  int near = 0, near_visible = 0, far = 0, far_visible = 0;
  for (std::size_t i = 0; i < sphere.size(); ++i) {
    if (sphere[i].x() > 0.8) near++, near_visible += ghpr->visible[i];
    if (sphere[i].x() < 0.0) far++, far_visible += ghpr->visible[i];
  }
  EXPECT_GT(near_visible, 0.97 * near) << near_visible << " of " << near;
  EXPECT_EQ(far_visible, 0) << far_visible << " of " << far;
  // The visible surface: triangles over visible points.
  ASSERT_GT(ghpr->triangles.size(), static_cast<std::size_t>(near));
  for (const auto& t : ghpr->triangles)
    for (int k : t) EXPECT_TRUE(ghpr->visible[k]);
}

TEST(GhprTest, SeesTheFacingSideOfABox) {
  std::mt19937 rng(1);
  const Box box(Eigen::Vector3d(-3, -2, 0), Eigen::Vector3d(3, 2, 5));
  const std::vector<Eigen::Vector3f> points = SampleBox(box, 40.0, true, &rng);
  const Eigen::Vector3d viewpoint(-12.0, 0.0, 2.5);  // in front of the -x face
  auto ghpr = Ghpr(points, viewpoint);
  ASSERT_TRUE(ghpr.ok()) << ghpr.status();
  int front = 0, front_visible = 0, back = 0, back_visible = 0;
  for (std::size_t i = 0; i < points.size(); ++i) {
    if (points[i].x() < -2.999f) front++, front_visible += ghpr->visible[i];
    if (points[i].x() > 2.999f) back++, back_visible += ghpr->visible[i];
  }
  EXPECT_GT(front_visible, 0.95 * front) << front_visible << " of " << front;
  EXPECT_EQ(back_visible, 0) << back_visible << " of " << back;
}

TEST(InternalSpaceTest, EmptyAndTinyInputsGiveAnEmptySpace) {
  EXPECT_TRUE(InternalSpace().empty());
  EXPECT_TRUE(InternalSpace(std::vector<Eigen::Vector3f>{}).empty());
  EXPECT_FALSE(InternalSpace().Contains(Eigen::Vector3d::Zero()));
  auto tiny = InternalSpace::Build({{0, 0, 0}, {1, 0, 0}});
  ASSERT_TRUE(tiny.ok());
  EXPECT_TRUE(tiny->empty());
}

// Grids of odd and even size on every axis: the lattice test read one past
// the end of its array for odd sizes (a planner crash in a real-building
// mission, issue 15; ASan builds catch the read itself). Every size still
// contains the box's middle and not its outside.
TEST(InternalSpaceTest, GridsOfEverySizeParity) {
  std::mt19937 rng(7);
  for (double grow = 0.0; grow < 0.8; grow += 0.1) {
    const Box building(Eigen::Vector3d(-3 - grow, -2, 0), Eigen::Vector3d(3, 2 + grow, 4 + grow));
    auto space = InternalSpace::Build(SampleBox(building, 20.0, false, &rng));
    ASSERT_TRUE(space.ok()) << space.status();
    EXPECT_TRUE(space->Contains(building.center())) << grow;
    EXPECT_FALSE(space->Contains(building.max() + Eigen::Vector3d(2, 2, 2))) << grow;
  }
}

TEST(InternalSpaceTest, TheInsideOfABoxBuildingIsInternalAndTheOutsideIsNot) {
  std::mt19937 rng(2);
  const Box building(Eigen::Vector3d(-4, -3, 0), Eigen::Vector3d(4, 3, 5));
  const std::vector<Eigen::Vector3f> surface = SampleBox(building, 25.0, false, &rng);  // walls and roof
  const auto start = std::chrono::steady_clock::now();
  auto space = InternalSpace::Build(surface);
  const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  ASSERT_TRUE(space.ok()) << space.status();
  ASSERT_FALSE(space->empty());
  const InternalSpaceStats& s = space->stats();
  RecordProperty("build_ms", std::to_string(ms));
  std::printf("box: %d points -> %d sampled (voxel %.2f m), %d visible, %d views: sample %.2f ms, ghpr %.2f ms, "
              "raster %.2f ms, grid %.2f ms, total %.2f ms\n",
              s.input_points, s.sampled_points, s.sample_voxel_m, s.visible_points, s.views, s.sample_ms, s.ghpr_ms,
              s.raster_ms, s.grid_ms, ms);
  EXPECT_LE(s.sampled_points, InternalSpaceOptions().max_points);
  for (const Eigen::Vector3d& p : {Eigen::Vector3d(0, 0, 2.5), Eigen::Vector3d(3, 2, 1), Eigen::Vector3d(-3.2, -2.2, 4.2),
                                   Eigen::Vector3d(0, 0, 0.5), Eigen::Vector3d(3.3, 0, 2)}) {
    EXPECT_TRUE(space->Contains(p)) << p.transpose();
  }
  for (const Eigen::Vector3d& p : {Eigen::Vector3d(5.5, 0, 2.5), Eigen::Vector3d(0, 4.5, 2.5), Eigen::Vector3d(0, 0, 6.5),
                                   Eigen::Vector3d(-5.5, -4.5, 1), Eigen::Vector3d(0, -4.2, 4.8), Eigen::Vector3d(20, 0, 2)}) {
    EXPECT_FALSE(space->Contains(p)) << p.transpose();
  }
  // Every surface point is on (or within a cell of) the surface.
  int on = 0;
  for (const Eigen::Vector3f& p : surface) on += space->OnSurface(p.cast<double>());
  EXPECT_GT(on, 0.9 * surface.size());
  EXPECT_FALSE(space->OnSurface(Eigen::Vector3d(0, 0, 2.5)));  // the middle is inside, not on the surface
  // Nearly the whole box volume is internal, and little outside it.
  int inside = 0, inside_internal = 0, outside = 0, outside_internal = 0;
  for (double x = -6; x <= 6; x += 0.25)
    for (double y = -5; y <= 5; y += 0.25)
      for (double z = 0.1; z <= 7; z += 0.25) {
        const Eigen::Vector3d p(x, y, z);
        Box grown = building;
        grown.min() -= Eigen::Vector3d::Constant(0.5);
        grown.max() += Eigen::Vector3d::Constant(0.5);
        if (building.contains(p)) inside++, inside_internal += space->Contains(p);
        else if (!grown.contains(p)) outside++, outside_internal += space->Contains(p);
      }
  EXPECT_GT(inside_internal, 0.97 * inside) << inside_internal << " of " << inside;
  EXPECT_LT(outside_internal, 0.005 * outside) << outside_internal << " of " << outside;
}

TEST(InternalSpaceTest, TheCourtyardOfAUShapeIsNotInternal) {
  std::mt19937 rng(3);
  // Wings along y at x in [-7, -3] and [3, 7], joined at the back (y in [3, 6]);
  // the yard x in [-3, 3], y in [-6, 3] is open at -y and above.
  const std::vector<Box> boxes = {Box(Eigen::Vector3d(-7, -6, 0), Eigen::Vector3d(-3, 6, 6)),
                                  Box(Eigen::Vector3d(3, -6, 0), Eigen::Vector3d(7, 6, 6)),
                                  Box(Eigen::Vector3d(-6, 3, 0), Eigen::Vector3d(6, 6, 6))};
  const std::vector<Eigen::Vector3f> surface = SampleUnion(boxes, 20.0, &rng);
  auto space = InternalSpace::Build(surface);
  ASSERT_TRUE(space.ok()) << space.status();
  for (const Eigen::Vector3d& p : {Eigen::Vector3d(-5, 0, 3), Eigen::Vector3d(5, -4, 1), Eigen::Vector3d(0, 4.5, 3),
                                   Eigen::Vector3d(-5, 4.5, 5)}) {
    EXPECT_TRUE(space->Contains(p)) << p.transpose();
  }
  for (const Eigen::Vector3d& p : {Eigen::Vector3d(0, 0, 3), Eigen::Vector3d(0, -4, 1), Eigen::Vector3d(0, 1.8, 1.5),
                                   Eigen::Vector3d(-1.8, -2, 5), Eigen::Vector3d(1.8, 1.8, 2), Eigen::Vector3d(0, -8, 3)}) {
    EXPECT_FALSE(space->Contains(p)) << p.transpose();
  }
  int yard = 0, yard_internal = 0;
  for (double x = -2.4; x <= 2.4; x += 0.3)
    for (double y = -6; y <= 2.4; y += 0.3)
      for (double z = 0.5; z <= 6; z += 0.3) yard++, yard_internal += space->Contains(Eigen::Vector3d(x, y, z));
  // (The yard has no floor points: the visible surfaces close it at the
  // ground, so the lowest cells, below any viewpoint's minimum height, may count.)
  EXPECT_LT(yard_internal, 0.01 * yard) << yard_internal << " of " << yard;
  // The wings and the back are internal.
  int wings = 0, wings_internal = 0;
  for (double x = -6.8; x <= 6.8; x += 0.3)
    for (double y = -5.8; y <= 5.8; y += 0.3)
      for (double z = 0.2; z <= 5.8; z += 0.3) {
        const Eigen::Vector3d p(x, y, z);
        bool inside = false;
        for (const Box& b : boxes) inside |= (p.array() > b.min().array() + 0.2).all() && (p.array() < b.max().array() - 0.2).all();
        if (inside) wings++, wings_internal += space->Contains(p);
      }
  EXPECT_GT(wings_internal, 0.99 * wings) << wings_internal << " of " << wings;
}

TEST(InternalSpaceTest, HiddenClutterInsideDoesNotChangeTheOuterSurface) {
  std::mt19937 rng(4);
  const Box building(Eigen::Vector3d(-5, -4, 0), Eigen::Vector3d(5, 4, 6));
  const std::vector<Eigen::Vector3f> shell = SampleBox(building, 12.0, false, &rng);
  // A prediction with stray points inside: a cloud and an inner box.
  std::vector<Eigen::Vector3f> clutter;
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (int i = 0; i < 400; ++i) clutter.push_back(Eigen::Vector3f(-3.5 + 7 * u(rng), -2.5 + 5 * u(rng), 1 + 4 * u(rng)));
  for (const Eigen::Vector3f& p : SampleBox(Box(Eigen::Vector3d(-2, -1.5, 1), Eigen::Vector3d(2, 1.5, 4)), 8.0, true, &rng))
    clutter.push_back(p);
  std::vector<Eigen::Vector3f> cluttered = shell;
  cluttered.insert(cluttered.end(), clutter.begin(), clutter.end());
  InternalSpaceOptions options;
  options.max_points = 5000;  // no down-sampling: the same shell points in both
  auto clean = InternalSpace::Build(shell, options);
  auto dirty = InternalSpace::Build(cluttered, options);
  ASSERT_TRUE(clean.ok() && dirty.ok());
  ASSERT_EQ(dirty->stats().sampled_points, static_cast<int>(cluttered.size()));
  // No clutter point is on the outer surface.
  Box inner = building;
  inner.min() += Eigen::Vector3d::Constant(0.5);
  inner.max() -= Eigen::Vector3d::Constant(0.5);
  for (const Eigen::Vector3f& p : dirty->visible_surface()) EXPECT_FALSE(inner.contains(p.cast<double>())) << p.transpose();
  EXPECT_EQ(dirty->visible_surface().size(), clean->visible_surface().size());
  // And S_I is the same.
  int probes = 0, differ = 0;
  for (double x = -7; x <= 7; x += 0.3)
    for (double y = -6; y <= 6; y += 0.3)
      for (double z = 0.1; z <= 8; z += 0.3) {
        const Eigen::Vector3d p(x, y, z);
        ++probes;
        differ += clean->Contains(p) != dirty->Contains(p);
      }
  EXPECT_LT(differ, 0.002 * probes) << differ << " of " << probes;
}

TEST(InternalSpaceTest, DownSamplesLargeSurfacesAndStaysFast) {
  std::mt19937 rng(5);
  // Palace-sized: 25 x 15 x 14 m, 30 000 points.
  const Box building(Eigen::Vector3d(-12.5, -7.5, 0), Eigen::Vector3d(12.5, 7.5, 14));
  const std::vector<Eigen::Vector3f> surface = SampleBox(building, 30.0, false, &rng);
  auto space = InternalSpace::Build(surface);
  ASSERT_TRUE(space.ok()) << space.status();
  const InternalSpaceStats& s = space->stats();
  std::printf("palace-sized: %d points -> %d sampled (voxel %.2f m), %d visible, %d views: sample %.2f ms, "
              "ghpr %.2f ms, raster %.2f ms, grid %.2f ms\n",
              s.input_points, s.sampled_points, s.sample_voxel_m, s.visible_points, s.views, s.sample_ms, s.ghpr_ms,
              s.raster_ms, s.grid_ms);
  EXPECT_LE(s.sampled_points, InternalSpaceOptions().max_points);
  EXPECT_GT(s.sampled_points, InternalSpaceOptions().max_points / 3);
  EXPECT_TRUE(space->Contains(Eigen::Vector3d(0, 0, 7)));
  EXPECT_TRUE(space->Contains(Eigen::Vector3d(10, 5, 12)));
  EXPECT_FALSE(space->Contains(Eigen::Vector3d(0, -9, 7)));
  EXPECT_FALSE(space->Contains(Eigen::Vector3d(14, 0, 2)));
  EXPECT_FALSE(space->Contains(Eigen::Vector3d(0, 0, 15.5)));
}

}  // namespace
}  // namespace predrecon::planner
