// Reading a mission dataset through client/colmap.h.
#include "eval/recon/dataset.h"

#include <cmath>
#include <filesystem>
#include <map>

#include <pcl/console/print.h>

#include "absl/strings/str_cat.h"
#include "client/colmap.h"
#include "core/point_cloud_io.h"

namespace predrecon::recon {

absl::StatusOr<Dataset> LoadDataset(const std::string& folder) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (!fs::is_directory(folder, ec)) return absl::NotFoundError(absl::StrCat("no dataset folder ", folder));
  const std::string colmap = folder + "/colmap";
  if (!fs::is_directory(colmap, ec)) {
    return absl::NotFoundError(absl::StrCat("no COLMAP model folder ", colmap,
                                            " (a mission dataset holds images/, manifest.csv and colmap/)"));
  }
  absl::StatusOr<client::ColmapModel> model = client::ReadColmapText(colmap);
  if (!model.ok()) return model.status();
  std::map<uint32_t, PinholeCamera> cameras;
  for (const client::ColmapCamera& c : model->cameras) {
    if (c.model != "PINHOLE") {
      return absl::InvalidArgumentError(
          absl::StrCat(colmap, "/cameras.txt: camera ", c.camera_id, " is ", c.model, ", only PINHOLE is supported"));
    }
    if (c.width_px <= 0 || c.height_px <= 0 || c.width_px > 20000 || c.height_px > 20000 || c.params.size() != 4 ||
        !(c.params[0] > 0) || !(c.params[1] > 0) || !std::isfinite(c.params[2]) || !std::isfinite(c.params[3])) {
      return absl::InvalidArgumentError(
          absl::StrCat(colmap, "/cameras.txt: camera ", c.camera_id, " has a bad size or focal length"));
    }
    PinholeCamera cam;
    cam.width_px = c.width_px;
    cam.height_px = c.height_px;
    cam.fx = c.params[0];
    cam.fy = c.params[1];
    cam.cx = c.params[2];
    cam.cy = c.params[3];
    cameras[c.camera_id] = cam;
  }
  if (model->images.empty()) return absl::InvalidArgumentError(absl::StrCat(colmap, "/images.txt lists no images"));
  Dataset dataset;
  dataset.folder = folder;
  for (const client::ColmapImage& im : model->images) {
    auto cam = cameras.find(im.camera_id);
    if (cam == cameras.end()) {
      return absl::InvalidArgumentError(
          absl::StrCat(colmap, "/images.txt: image ", im.image_id, " names unknown camera ", im.camera_id));
    }
    if (!im.t_C_W.allFinite() || !im.q_C_W.coeffs().allFinite()) {
      return absl::InvalidArgumentError(absl::StrCat(colmap, "/images.txt: image ", im.image_id, " has a bad pose"));
    }
    DatasetView v;
    v.image_id = im.image_id;
    v.name = im.name;
    v.image_path = folder + "/images/" + im.name;
    v.camera = cam->second;
    v.T_W_C = im.T_W_C();
    if (!fs::is_regular_file(v.image_path, ec)) {
      return absl::NotFoundError(absl::StrCat("image ", v.image_path, " (listed in ", colmap, "/images.txt) is missing"));
    }
    dataset.views.push_back(std::move(v));
  }
  const std::string map = folder + "/map.ply";
  if (fs::is_regular_file(map, ec)) {
    // PCL's PLY reader reports every property it skips (the camera element PCL writes).
    const pcl::console::VERBOSITY_LEVEL verbosity = pcl::console::getVerbosityLevel();
    pcl::console::setVerbosityLevel(pcl::console::L_ERROR);
    absl::StatusOr<PointCloud3f> cloud = ReadPointCloud(map);
    pcl::console::setVerbosityLevel(verbosity);
    if (cloud.ok() && !cloud->empty()) {
      dataset.prior_points_m = std::move(cloud->points_m);
      dataset.prior_path = map;
    }
  }
  return dataset;
}

Dataset EvenlySpacedSubset(const Dataset& dataset, int max_images) {
  const int n = static_cast<int>(dataset.views.size());
  if (max_images <= 0 || max_images >= n) return dataset;
  Dataset out;
  out.folder = dataset.folder;
  out.prior_points_m = dataset.prior_points_m;
  out.prior_path = dataset.prior_path;
  for (int k = 0; k < max_images; ++k) {
    const int i = max_images == 1 ? 0 : static_cast<int>(std::lround(static_cast<double>(k) * (n - 1) / (max_images - 1)));
    out.views.push_back(dataset.views[i]);
  }
  return out;
}

}  // namespace predrecon::recon
