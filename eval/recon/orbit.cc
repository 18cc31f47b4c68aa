// Ideal orbit datasets rendered with the simulator.
#include "eval/recon/orbit.h"

#include <cmath>
#include <filesystem>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "client/colmap.h"
#include "sim/renderer.h"
#include "sim/views.h"

namespace predrecon::recon {

absl::Status OrbitOptions::Validate() const {
  if (width_px < 16 || height_px < 16 || width_px > 8192 || height_px > 8192) {
    return absl::InvalidArgumentError("orbit image size must be in [16, 8192]");
  }
  if (!(hfov_rad > 0 && hfov_rad < M_PI) || !(vfov_rad > 0 && vfov_rad < M_PI)) {
    return absl::InvalidArgumentError("orbit fields of view must be in (0, pi)");
  }
  if (!(standoff_m > 0) || !std::isfinite(standoff_m)) return absl::InvalidArgumentError("standoff_m must be positive");
  if (ring_heights.empty()) return absl::InvalidArgumentError("ring_heights is empty");
  for (double h : ring_heights) {
    if (!std::isfinite(h) || h < 0 || h > 10) return absl::InvalidArgumentError("ring heights must be in [0, 10]");
  }
  if (views_per_ring < 3 || views_per_ring > 1000) return absl::InvalidArgumentError("views_per_ring must be in [3, 1000]");
  if (!std::isfinite(look_at_height)) return absl::InvalidArgumentError("look_at_height must be finite");
  return absl::OkStatus();
}

absl::StatusOr<Dataset> WriteOrbitDataset(const sim::Scene& scene, const OrbitOptions& o, const std::string& folder) {
  if (absl::Status s = o.Validate(); !s.ok()) return s;
  std::error_code ec;
  std::filesystem::create_directories(folder + "/images", ec);
  if (ec) return absl::UnavailableError(absl::StrCat("cannot create ", folder, "/images: ", ec.message()));
  sim::RendererOptions ro;
  ro.num_threads = o.render_threads;
  absl::StatusOr<sim::Renderer> renderer = sim::Renderer::Create(scene, ro);
  if (!renderer.ok()) return renderer.status();
  const PinholeCamera camera = PinholeCamera::FromFov(o.width_px, o.height_px, o.hfov_rad, o.vfov_rad, 0.25, 500.0);
  const Bounds3d& b = scene.target_bounds;
  const Eigen::Vector3d centre = b.center(), half = 0.5 * b.sizes();
  const double height = b.sizes().z();
  const Eigen::Vector3d look(centre.x(), centre.y(), b.min().z() + o.look_at_height * height);
  client::ColmapModel model;
  model.cameras.push_back(client::PinholeColmapCamera(1, camera));
  uint32_t id = 1;
  for (std::size_t r = 0; r < o.ring_heights.size(); ++r) {
    const double z = b.min().z() + o.ring_heights[r] * height;
    for (int k = 0; k < o.views_per_ring; ++k) {
      const double a = 2.0 * M_PI * (k + 0.5 * (r % 2)) / o.views_per_ring;
      const Eigen::Vector3d eye(centre.x() + (half.x() + o.standoff_m) * std::cos(a),
                                centre.y() + (half.y() + o.standoff_m) * std::sin(a), z);
      const Eigen::Isometry3d T_W_C = sim::LookAt(eye, look);
      absl::StatusOr<sim::ColorImage> image = renderer->RenderColor(camera, T_W_C);
      if (!image.ok()) return image.status();
      const std::string name = absl::StrFormat("%06u.png", id);
      if (absl::Status s = sim::WritePng(folder + "/images/" + name, *image); !s.ok()) return s;
      model.images.push_back(client::ColmapImage::FromPose(id, 1, name, T_W_C));
      ++id;
    }
  }
  if (absl::Status s = client::WriteColmapText(folder + "/colmap", model); !s.ok()) return s;
  return LoadDataset(folder);
}

}  // namespace predrecon::recon
