#include "core/proto_convert.h"

#include <cmath>
#include <cstring>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

namespace predrecon {
namespace {

using ::testing::HasSubstr;

TEST(ProtoConvertTest, Vec3RoundTrip) {
  const Eigen::Vector3d v(1.5, -2.25, 1e6);
  EXPECT_EQ(FromProto(ToProto(v)), v);
}

TEST(ProtoConvertTest, PoseYawIsNormalised) {
  v1::Pose p;
  p.mutable_position_m()->set_x(3);
  p.set_yaw_rad(3 * M_PI + 0.25);
  const Pose4 pose = FromProto(p);
  EXPECT_EQ(pose.position_m, Eigen::Vector3d(3, 0, 0));
  EXPECT_NEAR(pose.yaw_rad, -M_PI + 0.25, 1e-12);
  p.set_yaw_rad(-M_PI);  // the interval is (-pi, pi]
  EXPECT_NEAR(FromProto(p).yaw_rad, M_PI, 1e-12);
  p.set_yaw_rad(-7.0);
  EXPECT_NEAR(FromProto(p).yaw_rad, -7.0 + 2 * M_PI, 1e-12);
}

TEST(ProtoConvertTest, NormalizeAngleAndYawDistance) {
  EXPECT_NEAR(NormalizeAngle(2 * M_PI), 0.0, 1e-12);
  EXPECT_NEAR(NormalizeAngle(M_PI), M_PI, 1e-12);
  EXPECT_NEAR(YawDistance(0.1, 2 * M_PI - 0.1), 0.2, 1e-12);
  EXPECT_NEAR(YawDistance(-3.0, 3.0), 2 * M_PI - 6.0, 1e-12);
}

TEST(ProtoConvertTest, BoundsRoundTrip) {
  const Bounds3d b(Eigen::Vector3d(-1, -2, 0), Eigen::Vector3d(1, 2, 3));
  const Bounds3d back = FromProto(ToProto(b));
  EXPECT_EQ(back.min(), b.min());
  EXPECT_EQ(back.max(), b.max());
}

TEST(ProtoConvertTest, PointsAreLittleEndianFloat32) {
  PointCloud3f cloud;
  cloud.points_m = {{1.0f, -2.0f, 0.5f}, {3.25f, 4.0f, -8.0f}};
  const v1::PointCloud wire = ToProto(cloud);
  ASSERT_EQ(wire.xyz_f32le().size(), 24u);
  // 1.0f is 0x3f800000: bytes 00 00 80 3f in little-endian order.
  EXPECT_EQ(static_cast<unsigned char>(wire.xyz_f32le()[2]), 0x80);
  EXPECT_EQ(static_cast<unsigned char>(wire.xyz_f32le()[3]), 0x3f);
  EXPECT_TRUE(wire.normals_f32le().empty());
  auto back = FromProto(wire);
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(back->points_m, cloud.points_m);
  EXPECT_FALSE(back->has_normals());
}

TEST(ProtoConvertTest, NormalsRoundTrip) {
  PointCloud3f cloud;
  cloud.points_m = {{1, 2, 3}};
  cloud.normals = {{0, 1, 0}};
  auto back = FromProto(ToProto(cloud));
  ASSERT_TRUE(back.ok());
  EXPECT_EQ(back->normals, cloud.normals);
}

TEST(ProtoConvertTest, ConfidencesRoundTripAndAreChecked) {
  PointCloud3f cloud;
  cloud.points_m = {{1, 2, 3}, {4, 5, 6}};
  cloud.confidence = {0.25f, 1.0f};
  const v1::PointCloud wire = ToProto(cloud);
  EXPECT_EQ(wire.confidence_f32le().size(), 8u);
  auto back = FromProto(wire);
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(back->confidence, cloud.confidence);
  EXPECT_TRUE(ToProto(PointCloud3f{cloud.points_m, {}, {}}).confidence_f32le().empty());
  v1::PointCloud bad = wire;
  bad.set_confidence_f32le(EncodeFloats({0.5f}));
  EXPECT_THAT(FromProto(bad, "c").status().message(), HasSubstr("c.confidence_f32le: 1 values for 2 points"));
  bad.set_confidence_f32le(EncodeFloats({0.5f, -0.1f}));
  EXPECT_THAT(FromProto(bad, "c").status().message(), HasSubstr("not in [0, 1]"));
  bad.set_confidence_f32le(std::string(7, '\0'));
  EXPECT_THAT(FromProto(bad, "c").status().message(), HasSubstr("multiple of 4"));
}

TEST(ProtoConvertTest, RejectsLengthNotMultipleOf12) {
  v1::PointCloud wire;
  wire.set_xyz_f32le(std::string(13, '\0'));
  auto cloud = FromProto(wire, "partial_surface");
  ASSERT_FALSE(cloud.ok());
  EXPECT_EQ(cloud.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(cloud.status().message(), HasSubstr("partial_surface.xyz_f32le"));
}

TEST(ProtoConvertTest, RejectsNormalCountMismatch) {
  v1::PointCloud wire;
  wire.set_xyz_f32le(std::string(24, '\0'));
  wire.set_normals_f32le(std::string(12, '\0'));
  auto cloud = FromProto(wire, "c");
  ASSERT_FALSE(cloud.ok());
  EXPECT_THAT(cloud.status().message(), HasSubstr("c.normals_f32le"));
}

}  // namespace
}  // namespace predrecon
