// A mission's image dataset as the reconstruction reads it: the folder
// predrecon-fly writes (images/*.png, manifest.csv, colmap/ with
// cameras.txt, images.txt and an empty points3D.txt; client/dataset.h),
// read through client/colmap.h.
//
// Frames: T_W_C maps optical camera-frame points (core/camera.h: x right,
// y down, z forward) into the world frame W (z up, metres). Intrinsics
// follow core/camera.h (pixel centres at +0.5, as COLMAP).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "absl/status/statusor.h"
#include "core/camera.h"

namespace predrecon::recon {

struct DatasetView {
  uint32_t image_id = 0;
  std::string name;        // as in images.txt
  std::string image_path;  // folder/images/name
  PinholeCamera camera;    // full resolution, from cameras.txt
  Eigen::Isometry3d T_W_C = Eigen::Isometry3d::Identity();
};

struct Dataset {
  std::string folder;
  std::vector<DatasetView> views;  // in images.txt order
  // The mission's own map of the surface (folder/map.ply: the voxel map's
  // surface points from the drone's depth camera), when there is one; the
  // MVS takes its per-image depth ranges from it (as COLMAP takes them from
  // its sparse points). Empty: none.
  std::vector<Eigen::Vector3f> prior_points_m;
  std::string prior_path;
};

// Reads `folder`/colmap/{cameras,images}.txt and checks that every image
// file exists; reads `folder`/map.ply into prior_points_m when it is there
// and readable (it is optional). manifest.csv is not needed. Errors: kNotFound for a missing
// folder, COLMAP file or image (naming it); kDataLoss for a malformed COLMAP
// file (file and line); kInvalidArgument for a camera that is not PINHOLE,
// has a bad size or focal length, an image naming an unknown camera, or a
// model with no images.
absl::StatusOr<Dataset> LoadDataset(const std::string& folder);

// At most `max_images` views, evenly spaced over the dataset's order (the
// first and the last included); max_images <= 0 or >= size: all of them.
Dataset EvenlySpacedSubset(const Dataset& dataset, int max_images);

}  // namespace predrecon::recon
