// The image dataset a mission collects for multi-view stereo: when to take a
// picture (CapturePolicy), and the files (DatasetWriter): PNGs in images/, a
// manifest (manifest.csv: image, time, 4-DoF pose, camera centre and
// camera-to-world quaternion) and the COLMAP text model in colmap/.
//
// Frames: world W (z up, metres); the camera frame is the optical one of
// core/camera.h. Thread-safety: one thread at a time per object.
#pragma once

#include <cstdint>
#include <fstream>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/camera.h"
#include "core/geometry.h"
#include "core/image.h"

namespace predrecon::client {

struct CaptureOptions {
  // Resolution of the captured images (the field of view comes from the
  // mission's capture camera). Lower than the paper's 1280 x 720 by default:
  // colour rendering and PNG writing cost time on a small CPU (docs/mission.md).
  int width_px = 640;
  int height_px = 360;
  // A picture every period_s of mission time while the drone moves...
  double period_s = 0.4;
  // ... unless it has moved less than this and turned less than
  // still_angle_rad since the last one (no duplicates while hovering).
  double still_distance_m = 0.05;
  double still_angle_rad = 2.0 * M_PI / 180.0;
  // When > 0: also a picture as soon as the drone has moved this far, or
  // turned this much, since the last one, whatever the period.
  double distance_m = 0.0;
  double angle_rad = 0.0;
  // Write the PNGs (off: poses and coverage only, for fast tests).
  bool write_images = true;

  absl::Status Validate() const;
};

// Decides when to capture. Deterministic in mission time and pose.
class CapturePolicy {
 public:
  explicit CapturePolicy(const CaptureOptions& options) : options_(options) {}
  // True when a picture should be taken now; call Taken() when it is.
  bool ShouldCapture(double time_s, const Pose4& pose) const;
  void Taken(double time_s, const Pose4& pose);

 private:
  CaptureOptions options_;
  bool any_ = false;
  double last_time_s_ = 0.0;
  Pose4 last_pose_;
};

struct CapturedImage {
  uint32_t image_id = 0;  // 1, 2, ... (COLMAP ids)
  std::string name;       // file name in images/, e.g. "000001.png"
  double time_s = 0.0;    // mission time
  Pose4 pose;             // the drone's 4-DoF pose
  Eigen::Isometry3d T_W_C = Eigen::Isometry3d::Identity();
};

struct ManifestRow;

class DatasetWriter {
 public:
  // Creates `folder`/images (and colmap/ when finishing). `camera` is the
  // capture camera at the captured resolution. Errors: kUnavailable when a
  // folder cannot be created.
  static absl::StatusOr<DatasetWriter> Create(const std::string& folder, const PinholeCamera& camera,
                                              double pitch_rad, bool write_images);

  // Goes on with the dataset an interrupted mission left in `folder`
  // (predrecon-fly --resume): the images of `kept` (its manifest's rows, as
  // ReadManifest(path, true) gives them) are this dataset's first, the
  // manifest is rewritten with exactly those rows (temporary + rename: a torn
  // last row goes) and appended to from there; the next image gets the next
  // id. Errors: kDataLoss when a kept row's image file is missing (with
  // images written) or the ids are not 1, 2, ...; kUnavailable as Create.
  static absl::StatusOr<DatasetWriter> Resume(const std::string& folder, const PinholeCamera& camera,
                                              double pitch_rad, bool write_images,
                                              const std::vector<ManifestRow>& kept);

  // Records a picture taken at `pose` and `time_s`; writes `image` as PNG when
  // images are written (may be null otherwise), then appends its row to
  // manifest.csv and flushes it. Returns the record. A crash or a full disk
  // leaves every image recorded before it whole and in the manifest: the PNG
  // is written to a temporary and renamed, the manifest is append-only and
  // gets a row only once its image is there. Errors: kUnavailable naming the
  // file and the reason ("No space left on device"); the picture is then not
  // recorded.
  absl::StatusOr<CapturedImage> Add(double time_s, const Pose4& pose, const ColorImage* image);

  // Closes manifest.csv and writes colmap/{cameras,images,points3D}.txt.
  absl::Status Finish();

  const std::vector<CapturedImage>& images() const { return images_; }
  const PinholeCamera& camera() const { return camera_; }
  double pitch_rad() const { return pitch_rad_; }
  std::string manifest_path() const { return folder_ + "/manifest.csv"; }
  std::string colmap_folder() const { return folder_ + "/colmap"; }
  std::string image_folder() const { return folder_ + "/images"; }

 private:
  DatasetWriter() = default;
  static std::string FormatManifestRow(const CapturedImage& c, double pitch_rad);

  std::string folder_;
  std::unique_ptr<std::ofstream> manifest_;  // append-only, one row per recorded image
  PinholeCamera camera_;
  double pitch_rad_ = 0.0;
  bool write_images_ = true;
  std::vector<CapturedImage> images_;
};

// One row of manifest.csv.
struct ManifestRow {
  uint32_t image_id = 0;
  std::string name;
  double time_s = 0.0;
  Pose4 pose;
  Eigen::Vector3d camera_center_m = Eigen::Vector3d::Zero();
  Eigen::Quaterniond q_W_C = Eigen::Quaterniond::Identity();  // camera-to-world rotation
  std::string line;  // the row as written, without its newline
};

// Reads manifest.csv. Errors: kNotFound, or kDataLoss naming the line.
// With `drop_torn_tail`, a last line without its newline (a write the crash
// cut short) is left out instead.
absl::StatusOr<std::vector<ManifestRow>> ReadManifest(const std::string& path, bool drop_torn_tail = false);

}  // namespace predrecon::client
