// Dense MVS with known poses: neighbour selection, rectified SGBM per pair,
// multi-pair depth consistency, voxel fusion, outlier removal.
#include "eval/recon/mvs.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <mutex>
#include <filesystem>
#include <fstream>
#include <thread>

#include <unistd.h>

#include <Eigen/Eigenvalues>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "absl/container/flat_hash_map.h"
#include "absl/strings/str_cat.h"

namespace predrecon::recon {
namespace {

using Clock = std::chrono::steady_clock;

double Seconds(Clock::time_point since) { return std::chrono::duration<double>(Clock::now() - since).count(); }

double AngleBetween(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::atan2(a.cross(b).norm(), a.dot(b));
}

// A view's pose in the forms the geometry needs.
struct ViewGeometry {
  Eigen::Vector3d centre_W;
  Eigen::Vector3d axis_W;  // optical axis (camera z) in the world
  Eigen::Matrix3d R_C_W;
  Eigen::Vector3d t_C_W;
};

ViewGeometry GeometryOf(const DatasetView& v) {
  ViewGeometry g;
  g.centre_W = v.T_W_C.translation();
  g.axis_W = v.T_W_C.linear().col(2).normalized();
  g.R_C_W = v.T_W_C.linear().transpose();
  g.t_C_W = -(g.R_C_W * g.centre_W);
  return g;
}

// Closest approach of the rays c1 + s a1 and c2 + t a2 (unit a1, a2).
bool ClosestApproach(const Eigen::Vector3d& c1, const Eigen::Vector3d& a1, const Eigen::Vector3d& c2,
                     const Eigen::Vector3d& a2, double* s, double* t, double* gap) {
  const Eigen::Vector3d w = c1 - c2;
  const double b = a1.dot(a2), d = a1.dot(w), e = a2.dot(w);
  const double denom = 1.0 - b * b;
  if (denom < 1e-6) return false;
  *s = (b * e - d) / denom;
  *t = (e - b * d) / denom;
  *gap = ((c1 + *s * a1) - (c2 + *t * a2)).norm();
  return true;
}

double Median(std::vector<double> v) {
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

// A camera at the processed resolution, in OpenCV's pixel convention
// (pixel centres at integers: cx_cv = cx - 0.5).
struct ScaledCamera {
  int width_px = 0, height_px = 0;
  cv::Matx33d K;
  Eigen::Matrix3d K_inv;
};

ScaledCamera ScaleCamera(const PinholeCamera& c, double scale) {
  ScaledCamera s;
  s.width_px = std::max(1, static_cast<int>(std::lround(c.width_px * scale)));
  s.height_px = std::max(1, static_cast<int>(std::lround(c.height_px * scale)));
  const double sx = static_cast<double>(s.width_px) / c.width_px, sy = static_cast<double>(s.height_px) / c.height_px;
  const double fx = c.fx * sx, fy = c.fy * sy, cx = c.cx * sx - 0.5, cy = c.cy * sy - 0.5;
  s.K = cv::Matx33d(fx, 0, cx, 0, fy, cy, 0, 0, 1);
  Eigen::Matrix3d K;
  K << fx, 0, cx, 0, fy, cy, 0, 0, 1;
  s.K_inv = K.inverse();
  return s;
}

absl::StatusOr<cv::Mat> LoadImage(const DatasetView& v, const ScaledCamera& cam) {
  cv::Mat image;
  try {
    image = cv::imread(v.image_path, cv::IMREAD_COLOR);
  } catch (const cv::Exception& e) {
    return absl::DataLossError(absl::StrCat("cannot read image ", v.image_path, ": ", e.what()));
  }
  if (image.empty()) return absl::DataLossError(absl::StrCat("cannot read image ", v.image_path));
  if (image.cols != v.camera.width_px || image.rows != v.camera.height_px) {
    return absl::DataLossError(absl::StrCat("image ", v.image_path, " is ", image.cols, "x", image.rows,
                                            " but its camera in cameras.txt is ", v.camera.width_px, "x",
                                            v.camera.height_px));
  }
  if (image.cols != cam.width_px || image.rows != cam.height_px) {
    cv::Mat resized;
    cv::resize(image, resized, cv::Size(cam.width_px, cam.height_px), 0, 0, cv::INTER_AREA);
    return resized;
  }
  return image;
}

// Depth (z along the reference's optical axis, metres; 0: none) of every
// reference pixel from the pair (ref, src), searched within Z in [z_near, z_far].
cv::Mat PairDepth(const cv::Mat& ref_image, const ScaledCamera& ref_cam, const ViewGeometry& ref,
                  const cv::Mat& src_image, const ScaledCamera& src_cam, const ViewGeometry& src, double z_near,
                  double z_far, const MvsOptions& o) {
  const cv::Size size(ref_cam.width_px, ref_cam.height_px);
  cv::Mat depth(size, CV_32F, cv::Scalar(0));
  // x_src = R x_ref + T (stereoRectify's convention).
  const Eigen::Matrix3d R = src.R_C_W * ref.R_C_W.transpose();
  const Eigen::Vector3d T = src.t_C_W - R * ref.t_C_W;
  cv::Mat Rm(3, 3, CV_64F), Tm(3, 1, CV_64F);
  for (int r = 0; r < 3; ++r) {
    Tm.at<double>(r) = T[r];
    for (int c = 0; c < 3; ++c) Rm.at<double>(r, c) = R(r, c);
  }
  const cv::Mat K1(ref_cam.K), K2(src_cam.K), D = cv::Mat::zeros(1, 5, CV_64F);
  cv::Mat R1, R2, P1, P2, Q;
  cv::stereoRectify(K1, D, K2, D, size, Rm, Tm, R1, R2, P1, P2, Q, cv::CALIB_ZERO_DISPARITY, o.rectify_alpha, size);
  const bool vertical = std::abs(P2.at<double>(1, 3)) > std::abs(P2.at<double>(0, 3));
  const double f = P1.at<double>(0, 0);
  const double tx = vertical ? P2.at<double>(1, 3) / P2.at<double>(1, 1) : P2.at<double>(0, 3) / P2.at<double>(0, 0);
  const double baseline = std::abs(tx);
  if (!(baseline > 1e-6) || !(f > 0)) return depth;
  // SGBM wants the second view on the +x side of the first: transpose a
  // vertical pair, mirror a pair whose second view lies on the -x side.
  const bool flip = tx > 0;
  auto orient = [&](const cv::Mat& in) {
    cv::Mat out = in;
    if (vertical) cv::transpose(in, out);
    if (flip) cv::flip(out.clone(), out, 1);
    return out;
  };

  cv::Mat map_x, map_y, left, right;
  cv::initUndistortRectifyMap(K1, D, R1, P1, size, CV_32FC1, map_x, map_y);
  cv::remap(ref_image, left, map_x, map_y, cv::INTER_LINEAR, cv::BORDER_CONSTANT, cv::Scalar::all(0));
  cv::initUndistortRectifyMap(K2, D, R2, P2, size, CV_32FC1, map_x, map_y);
  cv::remap(src_image, right, map_x, map_y, cv::INTER_LINEAR, cv::BORDER_CONSTANT, cv::Scalar::all(0));
  left = orient(left);
  right = orient(right);

  const int span = left.cols;
  int min_disparity = std::max(0, static_cast<int>(std::floor(f * baseline / z_far)));
  const int max_disparity = static_cast<int>(std::ceil(f * baseline / z_near));
  int count = ((max_disparity - min_disparity + 1 + 15) / 16) * 16;
  count = std::min(count, std::max(16, (o.max_disparities / 16) * 16));
  if (min_disparity + count + o.block_size >= span) {
    if (min_disparity + 16 + o.block_size >= span) return depth;  // nothing near enough to match
    count = ((span - min_disparity - o.block_size - 1) / 16) * 16;
  }
  const int channels = left.channels();
  cv::Ptr<cv::StereoSGBM> sgbm = cv::StereoSGBM::create(
      min_disparity, count, o.block_size, 8 * channels * o.block_size * o.block_size,
      32 * channels * o.block_size * o.block_size, o.disp12_max_diff, o.pre_filter_cap, o.uniqueness_ratio,
      o.speckle_window, o.speckle_range, cv::StereoSGBM::MODE_SGBM_3WAY);
  cv::Mat disparity;
  sgbm->compute(left, right, disparity);  // CV_16S, 1/16 pixel
  if (flip) cv::flip(disparity.clone(), disparity, 1);
  if (vertical) {
    cv::Mat t;
    cv::transpose(disparity, t);
    disparity = t;
  }

  // Reference pixel -> rectified pixel: P1 R1 K^-1.
  Eigen::Matrix3d P1e, R1e;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) {
      P1e(r, c) = P1.at<double>(r, c);
      R1e(r, c) = R1.at<double>(r, c);
    }
  const Eigen::Matrix3d H = P1e * R1e * ref_cam.K_inv;
  const int16_t invalid_below = static_cast<int16_t>(min_disparity * 16);
  for (int y = 0; y < size.height; ++y) {
    float* row = depth.ptr<float>(y);
    for (int x = 0; x < size.width; ++x) {
      const Eigen::Vector3d h = H * Eigen::Vector3d(x, y, 1.0);
      if (!(h.z() > 1e-9)) continue;
      // Disparity at the rectified position: bilinear between four valid
      // samples within a pixel of each other, else the nearest sample.
      const double xf = h.x() / h.z(), yf = h.y() / h.z();
      const int xr = static_cast<int>(std::lround(xf)), yr = static_cast<int>(std::lround(yf));
      if (xr < 0 || yr < 0 || xr >= disparity.cols || yr >= disparity.rows) continue;
      double raw = disparity.at<int16_t>(yr, xr);
      if (raw < invalid_below || raw <= 0) continue;
      const int x0 = static_cast<int>(std::floor(xf)), y0 = static_cast<int>(std::floor(yf));
      if (x0 >= 0 && y0 >= 0 && x0 + 1 < disparity.cols && y0 + 1 < disparity.rows) {
        const int16_t a = disparity.at<int16_t>(y0, x0), b = disparity.at<int16_t>(y0, x0 + 1),
                      c = disparity.at<int16_t>(y0 + 1, x0), e = disparity.at<int16_t>(y0 + 1, x0 + 1);
        const int16_t lo = std::min({a, b, c, e}), hi = std::max({a, b, c, e});
        if (lo >= invalid_below && lo > 0 && hi - lo <= 16) {
          const double fx = xf - x0, fy = yf - y0;
          raw = (1 - fy) * ((1 - fx) * a + fx * b) + fy * ((1 - fx) * c + fx * e);
        }
      }
      const double z_rect = f * baseline / (raw / 16.0);
      // h.z() is (R1 ray).z for the ray with z = 1, so the depth along the reference axis is:
      row[x] = static_cast<float>(z_rect / h.z());
    }
  }
  return depth;
}

// Fusion grid: one accumulator per voxel, offsets from the voxel's corner in float.
struct VoxelSum {
  float x = 0, y = 0, z = 0;
  uint32_t r = 0, g = 0, b = 0;
  uint32_t n = 0;
};

uint64_t PackKey(int64_t x, int64_t y, int64_t z) {
  constexpr int64_t kBias = int64_t{1} << 20;
  auto part = [](int64_t v) { return static_cast<uint64_t>(std::clamp<int64_t>(v + kBias, 0, (kBias << 1) - 1)); };
  return (part(x) << 42) | (part(y) << 21) | part(z);
}

void UnpackKey(uint64_t key, int64_t* x, int64_t* y, int64_t* z) {
  constexpr int64_t kBias = int64_t{1} << 20;
  constexpr uint64_t kMask = (uint64_t{1} << 21) - 1;
  *x = static_cast<int64_t>((key >> 42) & kMask) - kBias;
  *y = static_cast<int64_t>((key >> 21) & kMask) - kBias;
  *z = static_cast<int64_t>(key & kMask) - kBias;
}

// The best-supported depth per pixel over a reference's pair depth maps:
// the mean of the largest group within `tolerance` of one of them, when
// that group has at least `min_support` members; 0 elsewhere.
cv::Mat CombinePairDepths(const std::vector<cv::Mat>& depths, int min_support, double tolerance) {
  if (depths.empty()) return cv::Mat();
  cv::Mat out(depths[0].size(), CV_32F, cv::Scalar(0));
  const int k = static_cast<int>(depths.size());
  std::vector<float> z(k);
  for (int y = 0; y < out.rows; ++y) {
    float* out_row = out.ptr<float>(y);
    for (int x = 0; x < out.cols; ++x) {
      int valid = 0;
      for (int a = 0; a < k; ++a) {
        z[a] = depths[a].at<float>(y, x);
        valid += z[a] > 0;
      }
      if (valid < min_support) continue;
      int best_support = 0;
      double best_depth = 0;
      for (int a = 0; a < k; ++a) {
        if (!(z[a] > 0)) continue;
        int support = 0;
        double sum = 0;
        for (int b = 0; b < k; ++b) {
          if (z[b] > 0 && std::abs(z[b] - z[a]) <= tolerance * z[a]) {
            ++support;
            sum += z[b];
          }
        }
        if (support > best_support) {
          best_support = support;
          best_depth = sum / support;
        }
      }
      if (best_support >= min_support) out_row[x] = static_cast<float>(best_depth);
    }
  }
  return out;
}

// The reference depths (0 elsewhere) that at least o.min_consistent_views of
// the `count` other depth maps confirm: the pixel's point, projected into
// view k (project(k, p_ref, &uv, &z)), meets a depth there within
// o.depth_tolerance of z. Depths near silhouettes are dropped first when
// o.edge_px > 0.
cv::Mat GeometricConsistency(
    const cv::Mat& depth, const ScaledCamera& cam, std::size_t count,
    const std::function<const cv::Mat&(std::size_t)>& other_depth,
    const std::function<bool(std::size_t, const Eigen::Vector3d&, Eigen::Vector2d*, double*)>& project,
    const MvsOptions& o) {
  cv::Mat out(depth.size(), CV_32F, cv::Scalar(0));
  if (count < static_cast<std::size_t>(o.min_consistent_views)) return out;
  const int r = o.edge_px;
  for (int y = 0; y < depth.rows; ++y) {
    const float* row = depth.ptr<float>(y);
    float* out_row = out.ptr<float>(y);
    for (int x = 0; x < depth.cols; ++x) {
      const float d = row[x];
      if (!(d > 0)) continue;
      bool edge = false;
      for (int dy = -r; dy <= r && !edge; ++dy) {
        const int yy = std::clamp(y + dy, 0, depth.rows - 1);
        const float* nrow = depth.ptr<float>(yy);
        for (int dx = -r; dx <= r; ++dx) {
          const int xx = std::clamp(x + dx, 0, depth.cols - 1);
          if (!(nrow[xx] > 0) || std::abs(nrow[xx] - d) > o.edge_jump * d * std::max(std::abs(dx), std::abs(dy))) {
            edge = true;
            break;
          }
        }
      }
      if (edge) continue;
      const Eigen::Vector3d p_ref = static_cast<double>(d) * (cam.K_inv * Eigen::Vector3d(x, y, 1.0));
      int agree = 0;
      double ratio_sum = 1.0;  // the agreeing depths, as multiples of d along the reference ray
      for (std::size_t k = 0; k < count; ++k) {
        Eigen::Vector2d uv;
        double z;
        if (!project(k, p_ref, &uv, &z)) continue;
        const cv::Mat& od = other_depth(k);
        const int u = static_cast<int>(std::lround(uv.x())), v = static_cast<int>(std::lround(uv.y()));
        if (u < 0 || v < 0 || u >= od.cols || v >= od.rows) continue;
        const float zo = od.at<float>(v, u);
        if (zo > 0 && std::abs(zo - z) <= o.depth_tolerance * z) {
          ++agree;
          ratio_sum += zo / z;
        }
      }
      // The surviving depth is the mean of the agreeing views' (fewer noise).
      if (agree >= o.min_consistent_views) out_row[x] = static_cast<float>(d * ratio_sum / (1 + agree));
    }
  }
  return out;
}

// Depth maps between the passes: float16 on disk (bounded memory).
absl::Status WriteDepthMap(const std::string& path, const cv::Mat& depth) {
  cv::Mat half;
  depth.convertTo(half, CV_16F);
  std::ofstream out(path, std::ios::binary);
  const int32_t size[2] = {half.cols, half.rows};
  out.write(reinterpret_cast<const char*>(size), sizeof size);
  for (int y = 0; y < half.rows; ++y) out.write(half.ptr<const char>(y), static_cast<std::streamsize>(half.cols) * 2);
  if (!out) return absl::UnavailableError(absl::StrCat("cannot write depth map ", path));
  return absl::OkStatus();
}

absl::StatusOr<cv::Mat> ReadDepthMap(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  int32_t size[2] = {0, 0};
  in.read(reinterpret_cast<char*>(size), sizeof size);
  if (!in || size[0] <= 0 || size[1] <= 0 || size[0] > 20000 || size[1] > 20000) {
    return absl::DataLossError(absl::StrCat("cannot read depth map ", path));
  }
  cv::Mat half(size[1], size[0], CV_16F);
  for (int y = 0; y < half.rows; ++y) in.read(half.ptr<char>(y), static_cast<std::streamsize>(half.cols) * 2);
  if (!in) return absl::DataLossError(absl::StrCat("truncated depth map ", path));
  cv::Mat depth;
  half.convertTo(depth, CV_32F);
  return depth;
}

// The folder for the depth maps: the one asked for, or a fresh temporary one
// that goes away with this object.
class WorkFolder {
 public:
  static absl::StatusOr<WorkFolder> Create(const std::string& asked) {
    namespace fs = std::filesystem;
    std::error_code ec;
    WorkFolder w;
    if (!asked.empty()) {
      w.path_ = asked;
      fs::create_directories(asked, ec);
    } else {
      static std::atomic<int> counter{0};
      w.path_ = (fs::temp_directory_path(ec) /
                 absl::StrCat("predrecon-mvs-", static_cast<long>(::getpid()), "-", counter.fetch_add(1)))
                    .string();
      w.remove_ = true;
      fs::remove_all(w.path_, ec);
      fs::create_directories(w.path_, ec);
    }
    if (ec || !fs::is_directory(w.path_)) {
      return absl::UnavailableError(absl::StrCat("cannot create the MVS work folder ", w.path_));
    }
    return w;
  }
  WorkFolder(WorkFolder&& other) noexcept : path_(std::move(other.path_)), remove_(other.remove_) {
    other.remove_ = false;
  }
  WorkFolder& operator=(WorkFolder&&) = delete;
  ~WorkFolder() {
    if (!remove_) return;
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  const std::string& path() const { return path_; }

 private:
  WorkFolder() = default;
  std::string path_;
  bool remove_ = false;
};

}  // namespace

namespace {

// Depth estimate and range of `view` from the prior map: the nearest prior
// point per cell of a 32 x 24 grid over the image. False when fewer than 12
// cells see the map.
bool PriorDepthRange(const std::vector<Eigen::Vector3f>& prior_m, const DatasetView& view, const ViewGeometry& g,
                     ViewNeighbours* vn) {
  if (prior_m.empty()) return false;
  constexpr int kCols = 32, kRows = 24;
  std::vector<double> nearest(kCols * kRows, 0.0);
  const Eigen::Matrix3f R = g.R_C_W.cast<float>();
  const Eigen::Vector3f t = g.t_C_W.cast<float>();
  const PinholeCamera& c = view.camera;
  for (const Eigen::Vector3f& p_W : prior_m) {
    const Eigen::Vector3f p = R * p_W + t;
    if (!(p.z() > 0.1f)) continue;
    const double u = c.fx * p.x() / p.z() + c.cx, v = c.fy * p.y() / p.z() + c.cy;
    if (!(u >= 0 && v >= 0 && u < c.width_px && v < c.height_px)) continue;
    const int cell = static_cast<int>(v * kRows / c.height_px) * kCols + static_cast<int>(u * kCols / c.width_px);
    double& d = nearest[cell];
    if (d == 0.0 || p.z() < d) d = p.z();
  }
  std::vector<double> depths;
  for (double d : nearest) {
    if (d > 0) depths.push_back(d);
  }
  if (depths.size() < 12) return false;
  std::sort(depths.begin(), depths.end());
  auto percentile = [&](double q) { return depths[static_cast<std::size_t>(q * (depths.size() - 1))]; };
  vn->depth_estimate_m = percentile(0.5);
  vn->depth_near_m = 0.8 * percentile(0.02);
  vn->depth_far_m = 1.2 * percentile(0.98);
  return true;
}

}  // namespace

absl::Status NeighbourOptions::Validate() const {
  if (max_neighbours < 1 || max_neighbours > 32) return absl::InvalidArgumentError("max_neighbours must be in [1, 32]");
  if (!(min_triangulation_angle_rad > 0) || !(max_triangulation_angle_rad > min_triangulation_angle_rad) ||
      !(max_triangulation_angle_rad < M_PI)) {
    return absl::InvalidArgumentError("triangulation angles must satisfy 0 < min < max < pi");
  }
  if (!(max_view_angle_rad > 0) || !(max_view_angle_rad <= M_PI)) {
    return absl::InvalidArgumentError("max_view_angle_rad must be in (0, pi]");
  }
  if (!(min_overlap >= 0 && min_overlap <= 1)) return absl::InvalidArgumentError("min_overlap must be in [0, 1]");
  if (!(min_separation_rad >= 0)) return absl::InvalidArgumentError("min_separation_rad must be >= 0");
  if (!(fallback_depth_m > 0) || !std::isfinite(fallback_depth_m)) {
    return absl::InvalidArgumentError("fallback_depth_m must be positive");
  }
  return absl::OkStatus();
}

std::vector<ViewNeighbours> SelectNeighbours(const Dataset& dataset, const NeighbourOptions& o) {
  const int n = static_cast<int>(dataset.views.size());
  std::vector<ViewGeometry> g;
  g.reserve(n);
  for (const DatasetView& v : dataset.views) g.push_back(GeometryOf(v));

  // Depth estimates. Where the optical axes of views looking the same way
  // converge at a real angle (orbits), the median of those convergence
  // depths; otherwise the depth along the axis of the point nearest to all
  // optical axes (least squares: the middle of what the views look at).
  std::vector<std::vector<double>> along(n);
  std::vector<double> all;
  for (int i = 0; i < n; ++i) {
    for (int j = i + 1; j < n; ++j) {
      const double axis_angle = AngleBetween(g[i].axis_W, g[j].axis_W);
      if (axis_angle > o.max_view_angle_rad || axis_angle < 0.5 * o.min_triangulation_angle_rad) continue;
      double s, t, gap;
      if (!ClosestApproach(g[i].centre_W, g[i].axis_W, g[j].centre_W, g[j].axis_W, &s, &t, &gap)) continue;
      const double baseline = (g[i].centre_W - g[j].centre_W).norm();
      if (s < 0.5 || t < 0.5 || gap > 0.2 * std::min(s, t) || baseline < 0.1 * std::min(s, t)) continue;
      along[i].push_back(s);
      along[j].push_back(t);
      all.push_back(s);
      all.push_back(t);
    }
  }
  Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
  Eigen::Vector3d rhs = Eigen::Vector3d::Zero();
  for (const ViewGeometry& v : g) {
    const Eigen::Matrix3d P = Eigen::Matrix3d::Identity() - v.axis_W * v.axis_W.transpose();
    A += P;
    rhs += P * v.centre_W;
  }
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(A);
  const bool centre_ok = n >= 2 && eig.eigenvalues().minCoeff() > 0.02 * n;
  const Eigen::Vector3d look_centre = centre_ok ? Eigen::Vector3d(A.ldlt().solve(rhs)) : Eigen::Vector3d::Zero();
  const double dataset_depth = all.empty() ? o.fallback_depth_m : Median(all);

  std::vector<ViewNeighbours> result(n);
  for (int i = 0; i < n; ++i) {
    ViewNeighbours& vn = result[i];
    const double to_centre = centre_ok ? (look_centre - g[i].centre_W).dot(g[i].axis_W) : 0.0;
    if (o.use_depth_prior && PriorDepthRange(dataset.prior_points_m, dataset.views[i], g[i], &vn)) {
      // vn's estimate and range are set.
    } else if (along[i].size() >= 3) {
      vn.depth_estimate_m = Median(along[i]);
    } else if (to_centre > 0.5) {
      vn.depth_estimate_m = to_centre;
    } else {
      vn.depth_estimate_m = dataset_depth;
    }
    const DatasetView& ref = dataset.views[i];
    const Eigen::Vector3d X = g[i].centre_W + vn.depth_estimate_m * g[i].axis_W;
    // A 5 x 5 grid of the reference's pixels at the estimated depth.
    std::vector<Eigen::Vector3d> grid;
    for (int a = 0; a < 5; ++a)
      for (int b = 0; b < 5; ++b) {
        const Eigen::Vector3d ray = ref.camera.Ray((a + 0.5) / 5 * ref.camera.width_px, (b + 0.5) / 5 * ref.camera.height_px);
        grid.push_back(ref.T_W_C * (vn.depth_estimate_m * ray));
      }
    std::vector<Neighbour> candidates;
    for (int j = 0; j < n; ++j) {
      if (j == i) continue;
      const double view_angle = AngleBetween(g[i].axis_W, g[j].axis_W);
      if (view_angle > o.max_view_angle_rad) continue;
      const double tri = AngleBetween(g[i].centre_W - X, g[j].centre_W - X);
      if (tri < o.min_triangulation_angle_rad || tri > o.max_triangulation_angle_rad) continue;
      const DatasetView& src = dataset.views[j];
      int seen = 0;
      for (const Eigen::Vector3d& p_W : grid) {
        Eigen::Vector2d uv;
        if (src.camera.Project(g[j].R_C_W * p_W + g[j].t_C_W, &uv)) ++seen;
      }
      const double overlap = seen / 25.0;
      if (overlap < o.min_overlap) continue;
      Neighbour nb;
      nb.view = j;
      nb.triangulation_angle_rad = tri;
      nb.baseline_m = (g[j].centre_W - g[i].centre_W).norm();
      nb.overlap = overlap;
      const double sigma = 10.0 * M_PI / 180.0;
      const double dt = (tri - o.preferred_triangulation_angle_rad) / sigma;
      nb.score = overlap * std::exp(-0.5 * dt * dt) * (0.5 + 0.5 * std::cos(view_angle));
      candidates.push_back(nb);
    }
    std::stable_sort(candidates.begin(), candidates.end(),
                     [](const Neighbour& a, const Neighbour& b) { return a.score > b.score; });
    for (const Neighbour& c : candidates) {
      if (static_cast<int>(vn.neighbours.size()) >= o.max_neighbours) break;
      const Eigen::Vector3d dir = (g[c.view].centre_W - X).normalized();
      bool distinct = true;
      for (const Neighbour& k : vn.neighbours) {
        if (AngleBetween(dir, (g[k.view].centre_W - X).normalized()) < o.min_separation_rad) distinct = false;
      }
      if (distinct) vn.neighbours.push_back(c);
    }
  }
  return result;
}

absl::Status MvsOptions::Validate() const {
  if (!(scale > 0.05 && scale <= 1.0)) return absl::InvalidArgumentError("scale must be in (0.05, 1]");
  if (threads < 0 || threads > 256) return absl::InvalidArgumentError("threads must be in [0, 256]");
  if (absl::Status s = neighbours.Validate(); !s.ok()) return s;
  if (!(near_factor > 0) || !(far_factor > near_factor)) {
    return absl::InvalidArgumentError("near_factor and far_factor must satisfy 0 < near < far");
  }
  if (!(min_depth_m > 0) || !(max_depth_m > min_depth_m)) {
    return absl::InvalidArgumentError("min_depth_m and max_depth_m must satisfy 0 < min < max");
  }
  if (max_disparities < 16 || max_disparities > 1024) {
    return absl::InvalidArgumentError("max_disparities must be in [16, 1024]");
  }
  if (!(rectify_alpha >= -1 && rectify_alpha <= 1)) return absl::InvalidArgumentError("rectify_alpha must be in [-1, 1]");
  if (block_size < 1 || block_size > 15 || block_size % 2 == 0) {
    return absl::InvalidArgumentError("block_size must be odd, in [1, 15]");
  }
  if (uniqueness_ratio < 0 || uniqueness_ratio > 100) return absl::InvalidArgumentError("uniqueness_ratio must be in [0, 100]");
  if (speckle_window < 0 || speckle_range < 0) return absl::InvalidArgumentError("speckle settings must be >= 0");
  if (pre_filter_cap < 1 || pre_filter_cap > 63) return absl::InvalidArgumentError("pre_filter_cap must be in [1, 63]");
  if (min_consistent_views < 1 || min_consistent_views > neighbours.max_neighbours) {
    return absl::InvalidArgumentError("min_consistent_views must be in [1, neighbours.max_neighbours]");
  }
  if (min_pair_support < 1 || min_pair_support > neighbours.max_neighbours) {
    return absl::InvalidArgumentError("min_pair_support must be in [1, neighbours.max_neighbours]");
  }
  if (!(depth_tolerance > 0 && depth_tolerance < 1)) return absl::InvalidArgumentError("depth_tolerance must be in (0, 1)");
  if (!(fusion_voxel_m > 0) || !std::isfinite(fusion_voxel_m)) {
    return absl::InvalidArgumentError("fusion_voxel_m must be positive");
  }
  if (edge_px < 0 || edge_px > 10) return absl::InvalidArgumentError("edge_px must be in [0, 10]");
  if (!(edge_jump > 0)) return absl::InvalidArgumentError("edge_jump must be positive");
  if (min_voxel_samples < 1) return absl::InvalidArgumentError("min_voxel_samples must be >= 1");
  if (outlier_neighbours < 0 || !(outlier_std_ratio > 0)) {
    return absl::InvalidArgumentError("outlier_neighbours must be >= 0 and outlier_std_ratio positive");
  }
  return absl::OkStatus();
}

absl::StatusOr<ColoredCloud> RunMvs(const Dataset& dataset, const MvsOptions& o, MvsSummary* summary) {
  if (absl::Status s = o.Validate(); !s.ok()) return s;
  if (dataset.views.empty()) return absl::InvalidArgumentError("the dataset has no images");
  const Clock::time_point start = Clock::now();
  const int n = static_cast<int>(dataset.views.size());
  const std::vector<ViewNeighbours> neighbours = SelectNeighbours(dataset, o.neighbours);
  std::vector<ViewGeometry> geometry;
  std::vector<ScaledCamera> cameras;
  for (const DatasetView& v : dataset.views) {
    geometry.push_back(GeometryOf(v));
    cameras.push_back(ScaleCamera(v.camera, o.scale));
  }
  absl::StatusOr<WorkFolder> work_folder = WorkFolder::Create(o.work_dir);
  if (!work_folder.ok()) return work_folder.status();
  auto depth_path = [&](int i) { return absl::StrCat(work_folder->path(), "/depth_", i, ".f16"); };

  std::mutex mutex;  // guards everything below that the workers share
  absl::Status error = absl::OkStatus();
  int done = 0, pairs = 0, references_with_points = 0;
  int64_t depth_samples = 0;
  std::vector<char> has_depth(n, 0);
  std::atomic<bool> failed{false};
  auto fail = [&](const absl::Status& status) {
    std::lock_guard<std::mutex> lock(mutex);
    if (error.ok()) error = status;
    failed = true;
  };
  int threads = o.threads > 0 ? o.threads : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  threads = std::min(threads, n);
  auto run_parallel = [&](const std::function<void(int)>& body) {
    std::atomic<int> next{0};
    auto worker = [&]() {
      while (!failed.load()) {
        const int i = next.fetch_add(1);
        if (i >= n) break;
        body(i);
      }
    };
    std::vector<std::thread> pool;
    for (int t = 1; t < threads; ++t) pool.emplace_back(worker);
    worker();
    for (std::thread& t : pool) t.join();
  };
  auto report = [&](int stage) {  // under `mutex`
    ++done;
    if (!o.progress) return;
    MvsProgress p;
    p.stage = stage;
    p.stage_name = stage == 1 ? "depth maps" : "fusion";
    p.done = done - (stage == 1 ? 0 : n);
    p.stage_total = n;
    p.overall_done = done;
    p.overall_total = 2 * n;
    o.progress(p);
  };

  // Pass 1: one depth map per reference from its pairs (best-supported depth per pixel).
  const Clock::time_point depth_start = Clock::now();
  run_parallel([&](int i) {
    const ViewNeighbours& vn = neighbours[i];
    int pair_count = 0;
    if (static_cast<int>(vn.neighbours.size()) >= o.min_pair_support) {
      absl::StatusOr<cv::Mat> ref_image = LoadImage(dataset.views[i], cameras[i]);
      if (!ref_image.ok()) return fail(ref_image.status());
      const double near = vn.depth_near_m > 0 ? vn.depth_near_m : o.near_factor * vn.depth_estimate_m;
      const double far = vn.depth_far_m > 0 ? vn.depth_far_m : o.far_factor * vn.depth_estimate_m;
      const double z_near = std::clamp(near, o.min_depth_m, o.max_depth_m);
      const double z_far = std::clamp(far, z_near * 1.01, o.max_depth_m);
      std::vector<cv::Mat> depths;
      for (const Neighbour& nb : vn.neighbours) {
        absl::StatusOr<cv::Mat> src_image = LoadImage(dataset.views[nb.view], cameras[nb.view]);
        if (!src_image.ok()) return fail(src_image.status());
        depths.push_back(PairDepth(*ref_image, cameras[i], geometry[i], *src_image, cameras[nb.view],
                                   geometry[nb.view], z_near, z_far, o));
        ++pair_count;
      }
      const cv::Mat depth = CombinePairDepths(depths, o.min_pair_support, o.depth_tolerance);
      if (absl::Status s = WriteDepthMap(depth_path(i), depth); !s.ok()) return fail(s);
      std::lock_guard<std::mutex> lock(mutex);
      has_depth[i] = 1;
    }
    std::lock_guard<std::mutex> lock(mutex);
    pairs += pair_count;
    report(1);
  });
  if (!error.ok()) return error;
  const double depth_seconds = Seconds(depth_start);

  // Pass 2: a reference's depth survives where at least min_consistent_views
  // other views' depth maps agree with it (geometric consistency); the
  // survivors are back-projected, coloured and fused into the voxel grid.
  const Clock::time_point fusion_start = Clock::now();
  absl::flat_hash_map<uint64_t, VoxelSum> grid;
  const double voxel = o.fusion_voxel_m;
  run_parallel([&](int i) {
    std::vector<Eigen::Vector3f> points;
    std::vector<Rgb> colors;
    if (has_depth[i]) {
      absl::StatusOr<cv::Mat> depth = ReadDepthMap(depth_path(i));
      if (!depth.ok()) return fail(depth.status());
      absl::StatusOr<cv::Mat> ref_image = LoadImage(dataset.views[i], cameras[i]);
      if (!ref_image.ok()) return fail(ref_image.status());
      struct Other {
        int view;
        cv::Mat depth;
        Eigen::Matrix3d R_j_i;  // reference camera frame -> view j's camera frame
        Eigen::Vector3d t_j_i;
      };
      std::vector<Other> others;
      for (const Neighbour& nb : neighbours[i].neighbours) {
        if (!has_depth[nb.view]) continue;
        absl::StatusOr<cv::Mat> d = ReadDepthMap(depth_path(nb.view));
        if (!d.ok()) return fail(d.status());
        Other other{nb.view, *d, geometry[nb.view].R_C_W * geometry[i].R_C_W.transpose(), Eigen::Vector3d::Zero()};
        other.t_j_i = geometry[nb.view].t_C_W - other.R_j_i * geometry[i].t_C_W;
        others.push_back(std::move(other));
      }
      const ScaledCamera& cam = cameras[i];
      const cv::Mat keep = GeometricConsistency(*depth, cam, others.size(), [&](std::size_t k) -> const cv::Mat& {
        return others[k].depth;
      }, [&](std::size_t k, const Eigen::Vector3d& p_ref, Eigen::Vector2d* uv, double* z) {
        const Eigen::Vector3d p = others[k].R_j_i * p_ref + others[k].t_j_i;
        if (!(p.z() > 1e-6)) return false;
        const ScaledCamera& c = cameras[others[k].view];
        const Eigen::Vector3d h(c.K(0, 0) * p.x() / p.z() + c.K(0, 2), c.K(1, 1) * p.y() / p.z() + c.K(1, 2), 1.0);
        *uv = h.head<2>();
        *z = p.z();
        return true;
      }, o);
      const Eigen::Matrix3d R_W_C = geometry[i].R_C_W.transpose();
      const Eigen::Vector3d& centre = geometry[i].centre_W;
      for (int y = 0; y < cam.height_px; ++y) {
        const float* row = keep.ptr<float>(y);
        for (int x = 0; x < cam.width_px; ++x) {
          if (!(row[x] > 0)) continue;
          const Eigen::Vector3d p_C = static_cast<double>(row[x]) * (cam.K_inv * Eigen::Vector3d(x, y, 1.0));
          points.push_back((R_W_C * p_C + centre).cast<float>());
          const cv::Vec3b bgr = ref_image->at<cv::Vec3b>(y, x);
          colors.push_back({bgr[2], bgr[1], bgr[0]});
        }
      }
    }
    std::lock_guard<std::mutex> lock(mutex);
    for (std::size_t p = 0; p < points.size(); ++p) {
      const Eigen::Vector3f& q = points[p];
      const int64_t vx = static_cast<int64_t>(std::floor(q.x() / voxel)),
                    vy = static_cast<int64_t>(std::floor(q.y() / voxel)),
                    vz = static_cast<int64_t>(std::floor(q.z() / voxel));
      VoxelSum& s = grid[PackKey(vx, vy, vz)];
      s.x += static_cast<float>(q.x() - vx * voxel);
      s.y += static_cast<float>(q.y() - vy * voxel);
      s.z += static_cast<float>(q.z() - vz * voxel);
      s.r += colors[p][0];
      s.g += colors[p][1];
      s.b += colors[p][2];
      ++s.n;
    }
    depth_samples += static_cast<int64_t>(points.size());
    references_with_points += !points.empty();
    report(2);
  });
  if (!error.ok()) return error;

  // Voxel centroids, in key order (deterministic whatever the thread count).
  std::vector<std::pair<uint64_t, VoxelSum>> cells(grid.begin(), grid.end());
  grid = {};
  std::sort(cells.begin(), cells.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
  ColoredCloud fused;
  for (const auto& [key, s] : cells) {
    if (s.n < static_cast<uint32_t>(o.min_voxel_samples)) continue;
    int64_t vx, vy, vz;
    UnpackKey(key, &vx, &vy, &vz);
    const double inv = 1.0 / s.n;
    fused.points_m.emplace_back(static_cast<float>(vx * voxel + s.x * inv), static_cast<float>(vy * voxel + s.y * inv),
                                static_cast<float>(vz * voxel + s.z * inv));
    fused.colors.push_back({static_cast<uint8_t>(s.r * inv + 0.5), static_cast<uint8_t>(s.g * inv + 0.5),
                            static_cast<uint8_t>(s.b * inv + 0.5)});
  }
  cells.clear();
  cells.shrink_to_fit();
  const double fusion_seconds = Seconds(fusion_start);
  const int64_t fused_points = static_cast<int64_t>(fused.size());
  const Clock::time_point outlier_start = Clock::now();
  if (o.outlier_neighbours > 0) {
    const std::vector<bool> keep = StatisticalInliers(fused.points_m, o.outlier_neighbours, o.outlier_std_ratio, threads);
    ColoredCloud kept;
    for (std::size_t p = 0; p < fused.size(); ++p) {
      if (!keep[p]) continue;
      kept.points_m.push_back(fused.points_m[p]);
      kept.colors.push_back(fused.colors[p]);
    }
    fused = std::move(kept);
  }
  if (summary != nullptr) {
    summary->images = n;
    summary->references_with_points = references_with_points;
    summary->pairs = pairs;
    summary->scale = o.scale;
    summary->width_px = cameras.front().width_px;
    summary->height_px = cameras.front().height_px;
    summary->depth_samples = depth_samples;
    summary->fused_points = fused_points;
    summary->outliers_removed = fused_points - static_cast<int64_t>(fused.size());
    summary->seconds = Seconds(start);
    summary->depth_seconds = depth_seconds;
    summary->fusion_seconds = fusion_seconds;
    summary->outlier_seconds = Seconds(outlier_start);
  }
  return fused;
}

}  // namespace predrecon::recon
