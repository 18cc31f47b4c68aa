// Embree 3 ray casting for the simulated cameras: 4 x 4 pixel tiles traced
// as rtcIntersect16 packets, bands of rows shared among threads.
#include "sim/renderer.h"

#include <embree3/rtcore.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <atomic>
#include <cmath>
#include <limits>
#include <thread>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "absl/strings/str_cat.h"
#include "sim/internal/texture.h"

namespace predrecon::sim {
namespace {

constexpr unsigned kTargetGeomId = 0;
constexpr unsigned kGroundGeomId = 1;
constexpr int kTile = 4;  // tiles of kTile x kTile pixels = one 16-ray packet
constexpr float kColorFar = 1.0e5f;

struct GeometryData {
  std::vector<Eigen::Vector3f> normals;  // unit, per triangle
  std::vector<uint16_t> materials;
};

absl::Status EmbreeError(RTCDevice device, absl::string_view what) {
  const RTCError e = rtcGetDeviceError(device);
  if (e == RTC_ERROR_NONE) return absl::OkStatus();
  return absl::InternalError(absl::StrCat("Embree error ", static_cast<int>(e), " while ", what));
}

absl::Status ValidateCamera(const PinholeCamera& c, const Eigen::Isometry3d& T_W_C) {
  if (c.width_px <= 0 || c.height_px <= 0 || c.width_px > 16384 || c.height_px > 16384) {
    return absl::InvalidArgumentError(
        absl::StrCat("camera size ", c.width_px, " x ", c.height_px, " px must lie in [1, 16384]"));
  }
  if (!(c.fx > 0) || !(c.fy > 0) || !std::isfinite(c.fx) || !std::isfinite(c.fy) || !std::isfinite(c.cx) ||
      !std::isfinite(c.cy)) {
    return absl::InvalidArgumentError("camera fx, fy must be positive and fx, fy, cx, cy finite");
  }
  if (!(c.min_range_m >= 0) || !(c.max_range_m > c.min_range_m) || !std::isfinite(c.max_range_m)) {
    return absl::InvalidArgumentError(
        absl::StrCat("camera range [", c.min_range_m, ", ", c.max_range_m, "] m must satisfy 0 <= min < max < inf"));
  }
  if (!T_W_C.matrix().allFinite()) return absl::InvalidArgumentError("T_W_C is not finite");
  const Eigen::Matrix3d R = T_W_C.linear();
  if ((R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() > 1e-6 || R.determinant() < 0) {
    return absl::InvalidArgumentError("T_W_C's rotation is not a proper rotation matrix");
  }
  return absl::OkStatus();
}

// Runs body(band) for bands [0, num_bands) on up to `threads` threads.
template <typename Body>
void ParallelBands(int num_bands, int threads, const Body& body) {
  threads = std::max(1, std::min(threads, num_bands));
  std::atomic<int> next{0};
  auto worker = [&]() {
    for (int b = next.fetch_add(1); b < num_bands; b = next.fetch_add(1)) body(b);
  };
  std::vector<std::thread> pool;
  pool.reserve(threads - 1);
  for (int t = 1; t < threads; ++t) pool.emplace_back(worker);
  worker();
  for (auto& t : pool) t.join();
}

uint64_t SplitMix64(uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

// Standard normal from (seed, index) by Box-Muller; reproducible per pixel.
double GaussianAt(uint64_t seed, uint64_t index) {
  const uint64_t a = SplitMix64(seed ^ SplitMix64(index * 2 + 1));
  const uint64_t b = SplitMix64(a);
  const double u1 = (static_cast<double>(a >> 11) + 1.0) * 0x1.0p-53;  // (0, 1]
  const double u2 = static_cast<double>(b >> 11) * 0x1.0p-53;
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * M_PI * u2);
}

// Camera-frame ray directions (x_C, y_C, 1) through the pixel centres,
// per column and per row.
struct PixelRays {
  std::vector<float> x, y;
  explicit PixelRays(const PinholeCamera& c) : x(c.width_px), y(c.height_px) {
    for (int col = 0; col < c.width_px; ++col) x[col] = static_cast<float>((col + 0.5 - c.cx) / c.fx);
    for (int row = 0; row < c.height_px; ++row) y[row] = static_cast<float>((row + 0.5 - c.cy) / c.fy);
  }
};

}  // namespace

struct Renderer::Impl {
  RendererOptions options;
  RTCDevice device = nullptr;
  RTCScene scene = nullptr;
  GeometryData geometry[2];

  ~Impl() {
    if (scene != nullptr) rtcReleaseScene(scene);
    if (device != nullptr) rtcReleaseDevice(device);
  }

  int Threads() const {
    if (options.num_threads > 0) return options.num_threads;
    return std::max(1u, std::thread::hardware_concurrency());
  }

  absl::Status AddMesh(const TriangleMesh& mesh, unsigned geom_id) {
    RTCGeometry geom = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_TRIANGLE);
    auto* v = static_cast<float*>(rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3,
                                                          3 * sizeof(float), mesh.num_vertices()));
    auto* idx = static_cast<unsigned*>(rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3,
                                                               3 * sizeof(unsigned), mesh.num_triangles()));
    if (v == nullptr || idx == nullptr) {
      rtcReleaseGeometry(geom);
      return absl::InternalError("Embree could not allocate geometry buffers");
    }
    for (std::size_t i = 0; i < mesh.num_vertices(); ++i) {
      for (int k = 0; k < 3; ++k) v[3 * i + k] = static_cast<float>(mesh.vertices_m[i][k]);
    }
    GeometryData& data = geometry[geom_id];
    data.normals.resize(mesh.num_triangles());
    data.materials = mesh.material_ids;
    for (std::size_t t = 0; t < mesh.num_triangles(); ++t) {
      for (int k = 0; k < 3; ++k) idx[3 * t + k] = static_cast<unsigned>(mesh.triangles[t][k]);
      data.normals[t] = mesh.FaceNormal(t).cast<float>();
    }
    rtcCommitGeometry(geom);
    rtcAttachGeometryByID(scene, geom, geom_id);
    rtcReleaseGeometry(geom);
    return EmbreeError(device, "adding a mesh");
  }

  // Traces the tile with top-left pixel (col0, row0); calls
  // hit(col, row, t, geom_id, prim_id, dir_W) for every pixel in the image
  // (geom_id RTC_INVALID_GEOMETRY_ID on a miss).
  template <typename HitFn>
  void TraceTile(const PinholeCamera& cam, const PixelRays& rays, const Eigen::Matrix3f& R, const Eigen::Vector3f& o,
                 int col0, int row0, float tfar, const HitFn& hit) const {
    alignas(64) int valid[16];
    alignas(64) RTCRayHit16 rh;
    for (int i = 0; i < 16; ++i) {
      const int col = col0 + (i % kTile), row = row0 + (i / kTile);
      valid[i] = (col < cam.width_px && row < cam.height_px) ? -1 : 0;
      const Eigen::Vector3f d = R.col(0) * rays.x[std::min(col, cam.width_px - 1)] +
                                R.col(1) * rays.y[std::min(row, cam.height_px - 1)] + R.col(2);
      rh.ray.org_x[i] = o.x();
      rh.ray.org_y[i] = o.y();
      rh.ray.org_z[i] = o.z();
      rh.ray.dir_x[i] = d.x();
      rh.ray.dir_y[i] = d.y();
      rh.ray.dir_z[i] = d.z();
      rh.ray.tnear[i] = 0.0f;
      rh.ray.tfar[i] = tfar;
      rh.ray.time[i] = 0.0f;
      rh.ray.mask[i] = 0xFFFFFFFFu;
      rh.ray.id[i] = i;
      rh.ray.flags[i] = 0;
      rh.hit.geomID[i] = RTC_INVALID_GEOMETRY_ID;
      rh.hit.instID[0][i] = RTC_INVALID_GEOMETRY_ID;
    }
    RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    ctx.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
    rtcIntersect16(valid, scene, &ctx, &rh);
    for (int i = 0; i < 16; ++i) {
      if (!valid[i]) continue;
      hit(col0 + (i % kTile), row0 + (i / kTile), rh.ray.tfar[i], rh.hit.geomID[i], rh.hit.primID[i],
          Eigen::Vector3f(rh.ray.dir_x[i], rh.ray.dir_y[i], rh.ray.dir_z[i]));
    }
  }
};

absl::Status RendererOptions::Validate() const {
  if (num_threads < 0 || num_threads > 256) {
    return absl::InvalidArgumentError("RendererOptions.num_threads must lie in [0, 256]");
  }
  if (!sun_direction_W.allFinite() || std::abs(sun_direction_W.norm() - 1.0) > 1e-6) {
    return absl::InvalidArgumentError("RendererOptions.sun_direction_W must be a unit vector");
  }
  if (!(ambient >= 0 && ambient <= 2) || !(diffuse >= 0 && diffuse <= 2)) {
    return absl::InvalidArgumentError("RendererOptions.ambient and diffuse must lie in [0, 2]");
  }
  return absl::OkStatus();
}

Renderer::Renderer(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Renderer::Renderer(Renderer&&) noexcept = default;
Renderer& Renderer::operator=(Renderer&&) noexcept = default;
Renderer::~Renderer() = default;

const RendererOptions& Renderer::options() const { return impl_->options; }

absl::StatusOr<Renderer> Renderer::Create(const Scene& scene, const RendererOptions& options) {
  if (absl::Status s = options.Validate(); !s.ok()) return s;
  if (absl::Status s = scene.target.Validate(); !s.ok()) {
    return absl::InvalidArgumentError(absl::StrCat("scene '", scene.name, "' target: ", s.message()));
  }
  if (absl::Status s = scene.ground.Validate(); !s.ok()) {
    return absl::InvalidArgumentError(absl::StrCat("scene '", scene.name, "' ground: ", s.message()));
  }
  auto impl = std::make_unique<Impl>();
  impl->options = options;
  // One build thread: the scenes are small, and idle Embree workers would
  // compete with the render threads for the cores.
  impl->device = rtcNewDevice("threads=1");
  if (impl->device == nullptr) {
    return absl::InternalError(absl::StrCat("rtcNewDevice failed (Embree error ",
                                            static_cast<int>(rtcGetDeviceError(nullptr)), ")"));
  }
  impl->scene = rtcNewScene(impl->device);
  rtcSetSceneBuildQuality(impl->scene, RTC_BUILD_QUALITY_HIGH);
  if (absl::Status s = impl->AddMesh(scene.target, kTargetGeomId); !s.ok()) return s;
  if (absl::Status s = impl->AddMesh(scene.ground, kGroundGeomId); !s.ok()) return s;
  rtcCommitScene(impl->scene);
  if (absl::Status s = EmbreeError(impl->device, "building the scene"); !s.ok()) return s;
  return Renderer(std::move(impl));
}

absl::StatusOr<DepthFrame> Renderer::RenderDepth(const PinholeCamera& camera, const Eigen::Isometry3d& T_W_C,
                                                 const DepthNoise& noise) const {
  if (absl::Status s = ValidateCamera(camera, T_W_C); !s.ok()) return s;
  if (!(noise.sigma_per_m2 >= 0) || !std::isfinite(noise.sigma_per_m2)) {
    return absl::InvalidArgumentError("DepthNoise.sigma_per_m2 must be finite and >= 0");
  }
  DepthFrame frame;
  frame.camera = camera;
  frame.T_W_C = T_W_C;
  frame.depth_m.assign(static_cast<std::size_t>(camera.pixel_count()), 0.0f);
  const Eigen::Matrix3f R = T_W_C.linear().cast<float>();
  const Eigen::Vector3f o = T_W_C.translation().cast<float>();
  // The direction has z_C = 1, so the hit distance t is the z-depth.
  const float tfar = static_cast<float>(camera.max_range_m);
  const float tmin = static_cast<float>(camera.min_range_m);
  const PixelRays rays(camera);
  const int bands = (camera.height_px + kTile - 1) / kTile;
  const int tiles_x = (camera.width_px + kTile - 1) / kTile;
  float* out = frame.depth_m.data();
  const int width = camera.width_px;
  ParallelBands(bands, impl_->Threads(), [&](int band) {
    for (int tx = 0; tx < tiles_x; ++tx) {
      impl_->TraceTile(camera, rays, R, o, tx * kTile, band * kTile, tfar,
                       [&](int col, int row, float t, unsigned geom, unsigned, const Eigen::Vector3f&) {
                         if (geom == RTC_INVALID_GEOMETRY_ID || t < tmin) return;
                         float z = t;
                         if (noise.sigma_per_m2 > 0) {
                           const uint64_t index = static_cast<uint64_t>(row) * width + col;
                           z += static_cast<float>(noise.sigma_per_m2 * t * t * GaussianAt(noise.seed, index));
                           if (z <= 0) z = 0;
                         }
                         out[static_cast<std::size_t>(row) * width + col] = z;
                       });
    }
  });
  return frame;
}

absl::StatusOr<ColorImage> Renderer::RenderColor(const PinholeCamera& camera, const Eigen::Isometry3d& T_W_C) const {
  if (absl::Status s = ValidateCamera(camera, T_W_C); !s.ok()) return s;
  ColorImage image;
  image.width_px = camera.width_px;
  image.height_px = camera.height_px;
  image.rgb.assign(static_cast<std::size_t>(camera.pixel_count()) * 3, 0);
  const Eigen::Matrix3f R = T_W_C.linear().cast<float>();
  const Eigen::Vector3f o = T_W_C.translation().cast<float>();
  const Eigen::Vector3f sun = impl_->options.sun_direction_W.cast<float>();
  const float ambient = static_cast<float>(impl_->options.ambient);
  const float diffuse = static_cast<float>(impl_->options.diffuse);
  const float inv_f = static_cast<float>(1.0 / std::min(camera.fx, camera.fy));
  const PixelRays rays(camera);
  const int bands = (camera.height_px + kTile - 1) / kTile;
  const int tiles_x = (camera.width_px + kTile - 1) / kTile;
  uint8_t* out = image.rgb.data();
  const int width = camera.width_px;
  const Impl& impl = *impl_;
  ParallelBands(bands, impl.Threads(), [&](int band) {
    for (int tx = 0; tx < tiles_x; ++tx) {
      impl.TraceTile(
          camera, rays, R, o, tx * kTile, band * kTile, kColorFar,
          [&](int col, int row, float t, unsigned geom, unsigned prim, const Eigen::Vector3f& d) {
            Eigen::Vector3f c;
            const float dn = d.norm();
            if (geom == RTC_INVALID_GEOMETRY_ID) {
              c = internal::SkyColor(d / dn);
            } else {
              const GeometryData& g = impl.geometry[geom];
              Eigen::Vector3f n = g.normals[prim];
              const Eigen::Vector3f p = o + d * t;
              float cos_view = n.dot(d) / dn;
              if (cos_view > 0) {  // seen from the back: shade the side that faces the camera
                n = -n;
              } else {
                cos_view = -cos_view;
              }
              // Surface size of one pixel: z-depth / focal length, stretched at grazing angles.
              const float footprint = t * inv_f * dn / std::max(0.25f, cos_view);
              const Eigen::Vector3f albedo = internal::Albedo(g.materials[prim], p, n, footprint);
              c = albedo * (ambient + diffuse * std::max(0.0f, n.dot(sun)));
            }
            uint8_t* px = out + (static_cast<std::size_t>(row) * width + col) * 3;
            for (int k = 0; k < 3; ++k) {
              px[k] = static_cast<uint8_t>(std::min(255.0f, std::max(0.0f, c[k] * 255.0f + 0.5f)));
            }
          });
    }
  });
  return image;
}

std::optional<RayHit> Renderer::Raycast(const Eigen::Vector3d& origin_W, const Eigen::Vector3d& direction_W,
                                        double max_range_m) const {
  const double len = direction_W.norm();
  if (!origin_W.allFinite() || !direction_W.allFinite() || !(len > 0) || !(max_range_m > 0)) return std::nullopt;
  const Eigen::Vector3d d = direction_W / len;
  RTCRayHit rh;
  rh.ray.org_x = static_cast<float>(origin_W.x());
  rh.ray.org_y = static_cast<float>(origin_W.y());
  rh.ray.org_z = static_cast<float>(origin_W.z());
  rh.ray.dir_x = static_cast<float>(d.x());
  rh.ray.dir_y = static_cast<float>(d.y());
  rh.ray.dir_z = static_cast<float>(d.z());
  rh.ray.tnear = 0.0f;
  rh.ray.tfar = static_cast<float>(std::min(max_range_m, 1.0e30));
  rh.ray.time = 0.0f;
  rh.ray.mask = 0xFFFFFFFFu;
  rh.ray.id = 0;
  rh.ray.flags = 0;
  rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
  rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
  RTCIntersectContext ctx;
  rtcInitIntersectContext(&ctx);
  rtcIntersect1(impl_->scene, &ctx, &rh);
  if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) return std::nullopt;
  const GeometryData& g = impl_->geometry[rh.hit.geomID];
  RayHit hit;
  hit.distance_m = rh.ray.tfar;
  hit.point_W = origin_W + d * hit.distance_m;
  hit.normal_W = g.normals[rh.hit.primID].cast<double>();
  hit.material_id = g.materials[rh.hit.primID];
  hit.is_ground = rh.hit.geomID == kGroundGeomId;
  hit.triangle_index = rh.hit.primID;
  hit.back_face = hit.normal_W.dot(d) > 0;
  return hit;
}

absl::Status WriteDepthPng(const std::string& path, const DepthFrame& frame) {
  const auto& c = frame.camera;
  if (c.width_px <= 0 || c.height_px <= 0 || frame.depth_m.size() != static_cast<std::size_t>(c.pixel_count())) {
    return absl::InvalidArgumentError(absl::StrCat(path, ": not written: the depth frame is empty or inconsistent"));
  }
  try {
    cv::Mat mm(c.height_px, c.width_px, CV_16UC1);
    for (int r = 0; r < c.height_px; ++r) {
      for (int col = 0; col < c.width_px; ++col) {
        const double z = frame.at(col, r);
        mm.at<uint16_t>(r, col) = static_cast<uint16_t>(std::min(65535.0, std::max(0.0, std::round(z * 1000.0))));
      }
    }
    if (!cv::imwrite(path, mm)) return absl::UnavailableError(absl::StrCat(path, ": cannot write the PNG"));
  } catch (const cv::Exception& e) {
    return absl::UnavailableError(absl::StrCat(path, ": cannot write the PNG: ", e.what()));
  }
  return absl::OkStatus();
}

}  // namespace predrecon::sim
