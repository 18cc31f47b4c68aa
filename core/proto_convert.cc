#include "core/proto_convert.h"

#include <cstdint>
#include <cstring>

#include "absl/base/config.h"
#include "absl/status/status.h"
#include "absl/strings/str_cat.h"

namespace predrecon {
namespace {

constexpr std::size_t kBytesPerPoint = 3 * sizeof(float);

inline float LoadF32Le(const unsigned char* p) {
  uint32_t u = static_cast<uint32_t>(p[0]) | (static_cast<uint32_t>(p[1]) << 8) |
               (static_cast<uint32_t>(p[2]) << 16) | (static_cast<uint32_t>(p[3]) << 24);
  float f;
  std::memcpy(&f, &u, sizeof(f));
  return f;
}

inline void StoreF32Le(float f, unsigned char* p) {
  uint32_t u;
  std::memcpy(&u, &f, sizeof(u));
  p[0] = u & 0xff;
  p[1] = (u >> 8) & 0xff;
  p[2] = (u >> 16) & 0xff;
  p[3] = (u >> 24) & 0xff;
}

}  // namespace

Eigen::Vector3d FromProto(const v1::Vec3& v) { return {v.x(), v.y(), v.z()}; }

void ToProto(const Eigen::Vector3d& v, v1::Vec3* out) {
  out->set_x(v.x());
  out->set_y(v.y());
  out->set_z(v.z());
}

v1::Vec3 ToProto(const Eigen::Vector3d& v) {
  v1::Vec3 out;
  ToProto(v, &out);
  return out;
}

Pose4 FromProto(const v1::Pose& p) {
  Pose4 out;
  out.position_m = FromProto(p.position_m());
  out.yaw_rad = NormalizeAngle(p.yaw_rad());
  return out;
}

v1::Pose ToProto(const Pose4& p) {
  v1::Pose out;
  ToProto(p.position_m, out.mutable_position_m());
  out.set_yaw_rad(NormalizeAngle(p.yaw_rad));
  return out;
}

Bounds3d FromProto(const v1::Bounds& b) { return Bounds3d(FromProto(b.min_m()), FromProto(b.max_m())); }

v1::Bounds ToProto(const Bounds3d& b) {
  v1::Bounds out;
  ToProto(b.min(), out.mutable_min_m());
  ToProto(b.max(), out.mutable_max_m());
  return out;
}

absl::StatusOr<std::vector<Eigen::Vector3f>> DecodePoints(const std::string& bytes,
                                                          const std::string& field) {
  if (bytes.size() % kBytesPerPoint != 0) {
    return absl::InvalidArgumentError(
        absl::StrCat(field, ": ", bytes.size(), " bytes is not a multiple of 12 (3 x float32 per point)"));
  }
  const std::size_t n = bytes.size() / kBytesPerPoint;
  std::vector<Eigen::Vector3f> points(n);
  const auto* p = reinterpret_cast<const unsigned char*>(bytes.data());
#ifdef ABSL_IS_LITTLE_ENDIAN
  if (n > 0) std::memcpy(points.data(), p, bytes.size());  // Vector3f is 3 packed floats
  static_assert(sizeof(Eigen::Vector3f) == kBytesPerPoint, "Vector3f must be 3 packed floats");
#else
  for (std::size_t i = 0; i < n; ++i, p += kBytesPerPoint) {
    points[i] = {LoadF32Le(p), LoadF32Le(p + 4), LoadF32Le(p + 8)};
  }
#endif
  (void)&LoadF32Le;
  return points;
}

std::string EncodePoints(const std::vector<Eigen::Vector3f>& points) {
  std::string bytes(points.size() * kBytesPerPoint, '\0');
  auto* p = reinterpret_cast<unsigned char*>(bytes.data());
#ifdef ABSL_IS_LITTLE_ENDIAN
  if (!points.empty()) std::memcpy(p, points.data(), bytes.size());
#else
  for (const auto& v : points) {
    StoreF32Le(v.x(), p);
    StoreF32Le(v.y(), p + 4);
    StoreF32Le(v.z(), p + 8);
    p += kBytesPerPoint;
  }
#endif
  (void)&StoreF32Le;
  return bytes;
}

absl::StatusOr<std::vector<float>> DecodeFloats(const std::string& bytes, const std::string& field) {
  if (bytes.size() % sizeof(float) != 0) {
    return absl::InvalidArgumentError(
        absl::StrCat(field, ": ", bytes.size(), " bytes is not a multiple of 4 (float32 per point)"));
  }
  std::vector<float> values(bytes.size() / sizeof(float));
  const auto* p = reinterpret_cast<const unsigned char*>(bytes.data());
  for (std::size_t i = 0; i < values.size(); ++i, p += sizeof(float)) values[i] = LoadF32Le(p);
  return values;
}

std::string EncodeFloats(const std::vector<float>& values) {
  std::string bytes(values.size() * sizeof(float), '\0');
  auto* p = reinterpret_cast<unsigned char*>(bytes.data());
  for (float v : values) {
    StoreF32Le(v, p);
    p += sizeof(float);
  }
  return bytes;
}

absl::StatusOr<PointCloud3f> FromProto(const v1::PointCloud& cloud, const std::string& field) {
  PointCloud3f out;
  auto points = DecodePoints(cloud.xyz_f32le(), field + ".xyz_f32le");
  if (!points.ok()) return points.status();
  out.points_m = std::move(*points);
  if (!cloud.normals_f32le().empty()) {
    auto normals = DecodePoints(cloud.normals_f32le(), field + ".normals_f32le");
    if (!normals.ok()) return normals.status();
    if (normals->size() != out.points_m.size()) {
      return absl::InvalidArgumentError(absl::StrCat(field, ".normals_f32le: ", normals->size(),
                                                     " normals for ", out.points_m.size(), " points"));
    }
    out.normals = std::move(*normals);
  }
  if (!cloud.confidence_f32le().empty()) {
    auto confidence = DecodeFloats(cloud.confidence_f32le(), field + ".confidence_f32le");
    if (!confidence.ok()) return confidence.status();
    if (confidence->size() != out.points_m.size()) {
      return absl::InvalidArgumentError(absl::StrCat(field, ".confidence_f32le: ", confidence->size(),
                                                     " values for ", out.points_m.size(), " points"));
    }
    for (std::size_t i = 0; i < confidence->size(); ++i) {
      const float c = (*confidence)[i];
      if (!(c >= 0.0f && c <= 1.0f)) {
        return absl::InvalidArgumentError(
            absl::StrCat(field, ".confidence_f32le: value ", i, " is ", c, ", not in [0, 1]"));
      }
    }
    out.confidence = std::move(*confidence);
  }
  return out;
}

v1::PointCloud ToProto(const PointCloud3f& cloud) {
  v1::PointCloud out;
  out.set_xyz_f32le(EncodePoints(cloud.points_m));
  if (!cloud.normals.empty()) out.set_normals_f32le(EncodePoints(cloud.normals));
  if (!cloud.confidence.empty()) out.set_confidence_f32le(EncodeFloats(cloud.confidence));
  return out;
}

}  // namespace predrecon
