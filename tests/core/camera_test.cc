#include "core/camera.h"

#include <cmath>

#include <gtest/gtest.h>

namespace predrecon {
namespace {

TEST(CameraTest, FromFovMatchesThePaperCameras) {
  const PinholeCamera depth = PinholeCamera::FromFov(640, 480, M_PI / 3, 46.8 * M_PI / 180, 0.25, 11.0);
  EXPECT_NEAR(depth.fx, 320.0 / std::tan(M_PI / 6), 1e-9);
  EXPECT_EQ(depth.cx, 320.0);
  EXPECT_EQ(depth.cy, 240.0);
  // The image corners lie on the field of view's edges.
  const Eigen::Vector3d right = depth.Ray(640, 240);
  EXPECT_NEAR(std::atan2(right.x(), right.z()), M_PI / 6, 1e-12);
}

TEST(CameraTest, ProjectInvertsRay) {
  const PinholeCamera c = PinholeCamera::FromFov(1280, 720, 80 * M_PI / 180, 60 * M_PI / 180, 0.25, 11);
  const Eigen::Vector3d p = c.Ray(100.5, 600.25) * 4.0;
  Eigen::Vector2d uv;
  ASSERT_TRUE(c.Project(p, &uv));
  EXPECT_NEAR(uv.x(), 100.5, 1e-9);
  EXPECT_NEAR(uv.y(), 600.25, 1e-9);
  EXPECT_FALSE(c.Project(Eigen::Vector3d(0, 0, -1), &uv));
  EXPECT_FALSE(c.Project(Eigen::Vector3d(10, 0, 1), &uv));
}

TEST(CameraTest, OpticalAxisFollowsYawAndPitch) {
  Pose4 pose;
  pose.position_m = {1, 2, 3};
  pose.yaw_rad = M_PI / 2;  // facing +y
  const Eigen::Isometry3d T = CameraPoseInWorld(pose);
  EXPECT_TRUE((T.linear() * Eigen::Vector3d::UnitZ()).isApprox(Eigen::Vector3d::UnitY(), 1e-12));
  EXPECT_TRUE((T.linear() * Eigen::Vector3d::UnitX()).isApprox(Eigen::Vector3d::UnitX(), 1e-12));  // right = +x
  EXPECT_TRUE((T.linear() * Eigen::Vector3d::UnitY()).isApprox(-Eigen::Vector3d::UnitZ(), 1e-12)); // down
  EXPECT_TRUE(T.translation().isApprox(pose.position_m));
  pose.yaw_rad = 0;
  const Eigen::Vector3d forward = CameraPoseInWorld(pose, 0.3).linear() * Eigen::Vector3d::UnitZ();
  EXPECT_NEAR(std::asin(forward.z()), 0.3, 1e-12);  // pitched up
  EXPECT_GT(forward.x(), 0);
}

TEST(CameraTest, LowestViewableNormalZ) {
  // Level camera, 60 deg vertical field of view: rays rise 30 deg; at most
  // 60 deg incidence a normal may point 90 deg down: everything is viewable.
  EXPECT_DOUBLE_EQ(LowestViewableNormalZ(0.0, M_PI / 3, M_PI / 3), -1.0);
  // Pitched 17 deg down: rays rise 13 deg; 60 deg incidence reaches 73 deg below the horizon.
  EXPECT_NEAR(LowestViewableNormalZ(-17 * M_PI / 180, M_PI / 3, M_PI / 3), -std::sin(73 * M_PI / 180), 1e-12);
  // A camera looking far down sees no surface facing down at all.
  EXPECT_GT(LowestViewableNormalZ(-80 * M_PI / 180, M_PI / 6, M_PI / 6), 0.0);
}

}  // namespace
}  // namespace predrecon
