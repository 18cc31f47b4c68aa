#include "eval/pictures.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "sim/views.h"

namespace predrecon::eval {

namespace {

PinholeCamera PictureCamera(const PictureOptions& o) {
  const double vfov = 2.0 * std::atan(std::tan(0.5 * o.hfov_rad) * o.height_px / o.width_px);
  return PinholeCamera::FromFov(o.width_px, o.height_px, o.hfov_rad, vfov, 0.05, 1e4);
}

// The image's pixels as an OpenCV matrix (RGB order; shares the buffer).
cv::Mat AsMat(sim::ColorImage* image) { return cv::Mat(image->height_px, image->width_px, CV_8UC3, image->rgb.data()); }

void Caption(cv::Mat* mat, const std::string& text) {
  int base = 0;
  const double scale = mat->cols / 1600.0 + 0.3;
  const cv::Size size = cv::getTextSize(text, cv::FONT_HERSHEY_SIMPLEX, scale, 2, &base);
  cv::rectangle(*mat, cv::Point(0, 0), cv::Point(size.width + 20, size.height + base + 16), cv::Scalar(0, 0, 0),
                cv::FILLED);
  cv::putText(*mat, text, cv::Point(10, size.height + 8), cv::FONT_HERSHEY_SIMPLEX, scale, cv::Scalar(255, 255, 255),
              2, cv::LINE_AA);
}

// Projection into a view with an occlusion test against its depth image.
struct View {
  PinholeCamera camera;
  Eigen::Isometry3d T_C_W;
  const DepthFrame* depth = nullptr;

  // Pixel of p_W; false when behind the camera or outside the image.
  bool Project(const Eigen::Vector3d& p_W, cv::Point2d* px, bool* visible, double tolerance_m) const {
    const Eigen::Vector3d p_C = T_C_W * p_W;
    Eigen::Vector2d uv;
    if (!camera.Project(p_C, &uv)) return false;
    *px = cv::Point2d(uv.x(), uv.y());
    const float d = depth->at(static_cast<int>(uv.x()), static_cast<int>(uv.y()));
    *visible = d <= 0 || p_C.z() <= d + tolerance_m;
    return true;
  }
};

absl::Status EnsureFolder(const std::string& folder) {
  std::error_code ec;
  std::filesystem::create_directories(folder, ec);
  if (ec) return absl::UnavailableError(absl::StrCat("cannot create ", folder, ": ", ec.message()));
  return absl::OkStatus();
}

// From blue (t = 0) through green to red (t = 1), RGB.
cv::Scalar Ramp(double t) {
  t = std::clamp(t, 0.0, 1.0);
  if (t < 0.5) return cv::Scalar(0, 510 * t, 255 - 510 * t);
  return cv::Scalar(510 * (t - 0.5), 255 - 510 * (t - 0.5), 0);
}

}  // namespace

absl::Status WritePathPictures(const sim::Renderer& renderer, const sim::Scene& scene,
                               const std::vector<Eigen::Vector3d>& path_m,
                               const std::vector<Eigen::Vector3d>& captures_m, const std::string& caption,
                               const std::string& folder, const PictureOptions& options) {
  if (absl::Status s = EnsureFolder(folder); !s.ok()) return s;
  Bounds3d bounds = scene.target_bounds;
  for (const auto& p : path_m) bounds.extend(p);
  const PinholeCamera camera = PictureCamera(options);
  const int thick = std::max(2, options.width_px / 400);
  for (const sim::NamedView& nv : sim::OverviewViews(bounds, camera)) {
    auto image = renderer.RenderColor(camera, nv.T_W_C);
    if (!image.ok()) return image.status();
    auto depth = renderer.RenderDepth(camera, nv.T_W_C);
    if (!depth.ok()) return depth.status();
    View view{camera, nv.T_W_C.inverse(), &*depth};
    cv::Mat mat = AsMat(&*image);
    // Capture positions under the path (white dots), then the path.
    for (const auto& c : captures_m) {
      cv::Point2d px;
      bool visible = false;
      if (view.Project(c, &px, &visible, 0.3) && visible) {
        cv::circle(mat, px, std::max(1, thick / 2), cv::Scalar(255, 255, 255), cv::FILLED, cv::LINE_AA);
      }
    }
    for (std::size_t i = 1; i < path_m.size(); ++i) {
      cv::Point2d a, b;
      bool va = false, vb = false;
      if (!view.Project(path_m[i - 1], &a, &va, 0.3) || !view.Project(path_m[i], &b, &vb, 0.3)) continue;
      const cv::Scalar colour = Ramp(static_cast<double>(i) / path_m.size());
      if (va && vb) {
        cv::line(mat, a, b, colour, thick, cv::LINE_AA);
      } else {
        cv::line(mat, a, b, colour * 0.45 + cv::Scalar(70, 70, 70), 1, cv::LINE_AA);
      }
    }
    if (!path_m.empty()) {
      cv::Point2d px;
      bool visible = false;
      if (view.Project(path_m.front(), &px, &visible, 0.3)) {
        cv::circle(mat, px, 4 * thick, cv::Scalar(0, 255, 0), thick, cv::LINE_AA);
      }
      if (view.Project(path_m.back(), &px, &visible, 0.3)) {
        const cv::Point2d d(4 * thick, 4 * thick);
        cv::rectangle(mat, px - d, px + d, cv::Scalar(255, 0, 0), thick, cv::LINE_AA);
      }
    }
    Caption(&mat, absl::StrCat(nv.name, ": ", caption));
    if (absl::Status s = sim::WritePng(absl::StrCat(folder, "/path_", nv.name, ".png"), *image); !s.ok()) return s;
  }
  return absl::OkStatus();
}

absl::Status WriteCoveragePictures(const sim::Renderer& renderer, const sim::Scene& scene,
                                   const CoverageEvaluator& coverage, const std::string& caption,
                                   const std::string& folder, const PictureOptions& options) {
  if (absl::Status s = EnsureFolder(folder); !s.ok()) return s;
  const PinholeCamera camera = PictureCamera(options);
  const Bounds3d& b = scene.target_bounds;
  const Eigen::Vector3d c = b.center();
  const double r = 0.5 * b.diagonal().norm();
  const double half_fov = std::min(std::atan(0.5 * camera.width_px / camera.fx),
                                   std::atan(0.5 * camera.height_px / camera.fy));
  const double d = 1.05 * r / std::sin(half_fov);
  auto oblique = [&](double az_deg, double el_deg) {
    const double az = az_deg * M_PI / 180.0, el = el_deg * M_PI / 180.0;
    return sim::LookAt(c + d * Eigen::Vector3d(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el)), c);
  };
  const std::vector<sim::NamedView> views = {
      {"top", sim::LookAt(c + Eigen::Vector3d(0, 0, d), c)}, {"front", oblique(-125, 35)}, {"back", oblique(55, 35)}};
  const PointCloud3f& samples = coverage.samples();
  const int radius = std::max(1, options.width_px / 640);
  for (const sim::NamedView& nv : views) {
    auto image = renderer.RenderColor(camera, nv.T_W_C);
    if (!image.ok()) return image.status();
    auto depth = renderer.RenderDepth(camera, nv.T_W_C);
    if (!depth.ok()) return depth.status();
    View view{camera, nv.T_W_C.inverse(), &*depth};
    cv::Mat mat = AsMat(&*image);
    cv::Mat grey;
    cv::cvtColor(mat, grey, cv::COLOR_RGB2GRAY);
    cv::cvtColor(grey, grey, cv::COLOR_GRAY2RGB);
    cv::addWeighted(grey, 0.7, cv::Scalar(40, 40, 40), 0.0, 40.0, grey);
    grey.copyTo(mat);
    for (std::size_t i = 0; i < samples.size(); ++i) {
      cv::Point2d px;
      bool visible = false;
      if (!view.Project(samples.points_m[i].cast<double>(), &px, &visible, 0.08) || !visible) continue;
      if (samples.has_normals()) {  // faces turned away from this view are seen from elsewhere
        const Eigen::Vector3d to_eye = nv.T_W_C.translation() - samples.points_m[i].cast<double>();
        if (samples.normals[i].cast<double>().dot(to_eye) <= 0) continue;
      }
      const cv::Scalar colour = coverage.covered()[i] ? cv::Scalar(40, 200, 40) : cv::Scalar(230, 30, 30);
      cv::circle(mat, px, radius, colour, cv::FILLED);
    }
    Caption(&mat, absl::StrCat(nv.name, ": ", caption));
    if (absl::Status s = sim::WritePng(absl::StrCat(folder, "/coverage_", nv.name, ".png"), *image); !s.ok()) return s;
  }
  return absl::OkStatus();
}

}  // namespace predrecon::eval
