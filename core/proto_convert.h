// Conversion between the predrecon.v1 wire messages and the Eigen types of
// geometry.h. Conversions do not validate; call validation.h first on
// anything that came over the wire. Yaw is normalised to (-pi, pi] on the way
// in. Point bytes are little-endian float32 on the wire whatever the host.
#pragma once

#include <string>

#include "absl/status/statusor.h"
#include "core/geometry.h"
#include "predrecon/v1/geometry.pb.h"

namespace predrecon {

Eigen::Vector3d FromProto(const v1::Vec3& v);
v1::Vec3 ToProto(const Eigen::Vector3d& v);
void ToProto(const Eigen::Vector3d& v, v1::Vec3* out);

Pose4 FromProto(const v1::Pose& p);
v1::Pose ToProto(const Pose4& p);

Bounds3d FromProto(const v1::Bounds& b);
v1::Bounds ToProto(const Bounds3d& b);

// Decodes packed float32 xyz bytes. Fails with INVALID_ARGUMENT when the
// length is not a multiple of 12 (the message names `field`).
absl::StatusOr<std::vector<Eigen::Vector3f>> DecodePoints(const std::string& bytes,
                                                          const std::string& field = "points");
std::string EncodePoints(const std::vector<Eigen::Vector3f>& points);
// Packed float32 scalars (PointCloud.confidence_f32le). Decoding fails with
// INVALID_ARGUMENT naming `field` when the length is not a multiple of 4.
absl::StatusOr<std::vector<float>> DecodeFloats(const std::string& bytes, const std::string& field);
std::string EncodeFloats(const std::vector<float>& values);

// Whole cloud, with normals and confidences when present. Fails like
// DecodePoints, and when the normals' or confidences' count differs from the
// points', or a confidence is outside [0, 1].
absl::StatusOr<PointCloud3f> FromProto(const v1::PointCloud& cloud,
                                       const std::string& field = "cloud");
v1::PointCloud ToProto(const PointCloud3f& cloud);

// Number of points a wire cloud holds (bytes / 12, rounded down).
inline std::size_t PointCount(const v1::PointCloud& cloud) { return cloud.xyz_f32le().size() / 12; }

}  // namespace predrecon
