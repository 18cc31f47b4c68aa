// COLMAP's text model (https://colmap.github.io/format.html) for the images a
// mission captured: cameras.txt (one PINHOLE camera), images.txt (one pose per
// image) and an empty points3D.txt, so `colmap point_triangulator` and the
// dense MVS steps can run on the dataset with the known poses. A reader parses
// the same files back (tests, tools).
//
// Frames: COLMAP stores world-to-camera, R_C_W as the quaternion
// (qw, qx, qy, qz) and t_C_W, so a world point X maps to R X + t in the
// optical camera frame (x right, y down, z forward: core/camera.h). The
// camera centre in the world is -R^T t.
//
// Thread-safety: free functions on values.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/camera.h"

namespace predrecon::client {

struct ColmapCamera {
  uint32_t camera_id = 1;
  std::string model = "PINHOLE";  // the writer writes only PINHOLE
  int width_px = 0;
  int height_px = 0;
  std::vector<double> params;  // PINHOLE: fx, fy, cx, cy (pixels)
};

struct ColmapImage {
  uint32_t image_id = 0;
  Eigen::Quaterniond q_C_W = Eigen::Quaterniond::Identity();  // world-to-camera rotation
  Eigen::Vector3d t_C_W = Eigen::Vector3d::Zero();            // world-to-camera translation, metres
  uint32_t camera_id = 1;
  std::string name;  // file name relative to the image folder

  // The camera pose in the world, T_W_C (the inverse of the stored transform).
  Eigen::Isometry3d T_W_C() const;
  // From T_W_C, normalising the quaternion and choosing qw >= 0.
  static ColmapImage FromPose(uint32_t image_id, uint32_t camera_id, std::string name,
                              const Eigen::Isometry3d& T_W_C);
};

struct ColmapModel {
  std::vector<ColmapCamera> cameras;
  std::vector<ColmapImage> images;
};

// The PINHOLE camera of `camera`: fx, fy, cx, cy. COLMAP puts pixel centres
// at +0.5 as core/camera.h does, so the intrinsics carry over unchanged.
ColmapCamera PinholeColmapCamera(uint32_t camera_id, const PinholeCamera& camera);

// Writes cameras.txt, images.txt and points3D.txt into `folder` (created if
// missing). Images get an empty POINTS2D line. Errors: kUnavailable when a
// file cannot be written.
absl::Status WriteColmapText(const std::string& folder, const ColmapModel& model);

// Reads cameras.txt and images.txt from `folder` (points3D.txt is not read).
// Errors: kNotFound for a missing file, kDataLoss naming the file and line for
// a malformed one.
absl::StatusOr<ColmapModel> ReadColmapText(const std::string& folder);

}  // namespace predrecon::client
