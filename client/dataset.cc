// Capture decisions and the dataset files (PNG, manifest, COLMAP text).
#include "client/dataset.h"

#include <cerrno>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_split.h"
#include "client/colmap.h"
#include "core/file_io.h"
#include "core/image_io.h"
#include "core/status_macros.h"

namespace predrecon::client {

absl::Status CaptureOptions::Validate() const {
  if (width_px < 16 || height_px < 16 || width_px > 8192 || height_px > 8192) {
    return absl::InvalidArgumentError("capture width_px, height_px: must be in [16, 8192]");
  }
  if (!(period_s > 0) || !std::isfinite(period_s)) return absl::InvalidArgumentError("capture period_s: must be > 0");
  if (!(still_distance_m >= 0) || !(still_angle_rad >= 0) || !(distance_m >= 0) || !(angle_rad >= 0)) {
    return absl::InvalidArgumentError("capture still_distance_m, still_angle_rad, distance_m, angle_rad: must be >= 0");
  }
  return absl::OkStatus();
}

bool CapturePolicy::ShouldCapture(double time_s, const Pose4& pose) const {
  if (!any_) return true;
  const double moved = (pose.position_m - last_pose_.position_m).norm();
  const double turned = YawDistance(pose.yaw_rad, last_pose_.yaw_rad);
  if (options_.distance_m > 0 && moved >= options_.distance_m) return true;
  if (options_.angle_rad > 0 && turned >= options_.angle_rad) return true;
  if (time_s - last_time_s_ < options_.period_s - 1e-9) return false;
  return moved >= options_.still_distance_m || turned >= options_.still_angle_rad;
}

void CapturePolicy::Taken(double time_s, const Pose4& pose) {
  any_ = true;
  last_time_s_ = time_s;
  last_pose_ = pose;
}

namespace {
constexpr char kManifestHeader[] =
    "image_id,name,time_s,x_m,y_m,z_m,yaw_rad,pitch_rad,cam_x_m,cam_y_m,cam_z_m,qw,qx,qy,qz\n";
}  // namespace

absl::StatusOr<DatasetWriter> DatasetWriter::Resume(const std::string& folder, const PinholeCamera& camera,
                                                    double pitch_rad, bool write_images,
                                                    const std::vector<ManifestRow>& kept) {
  DatasetWriter w;
  w.folder_ = folder;
  w.camera_ = camera;
  w.pitch_rad_ = pitch_rad;
  w.write_images_ = write_images;
  std::error_code ec;
  std::filesystem::create_directories(w.image_folder(), ec);
  if (ec) return absl::UnavailableError(absl::StrCat("cannot create ", w.image_folder(), ": ", ec.message()));
  std::string content = kManifestHeader;
  for (const ManifestRow& r : kept) {
    if (r.image_id != w.images_.size() + 1) {
      return absl::DataLossError(absl::StrCat(w.manifest_path(), ": image ", w.images_.size() + 1,
                                              " expected, found image_id ", r.image_id));
    }
    CapturedImage c;
    c.image_id = r.image_id;
    c.name = r.name;
    c.time_s = r.time_s;
    c.pose = r.pose;
    c.T_W_C = CameraPoseInWorld(r.pose, pitch_rad);
    if (write_images && !std::filesystem::is_regular_file(w.image_folder() + "/" + c.name, ec)) {
      return absl::DataLossError(absl::StrCat(w.manifest_path(), " lists ", c.name, ", which is not in ",
                                              w.image_folder()));
    }
    content += r.line.empty() ? FormatManifestRow(c, pitch_rad) : r.line + "\n";  // as written: byte for byte
    w.images_.push_back(std::move(c));
  }
  RETURN_IF_ERROR(WriteFileAtomically(w.manifest_path(), content.data(), content.size()));
  w.manifest_ = std::make_unique<std::ofstream>(w.manifest_path(), std::ios::app);
  if (!*w.manifest_) return absl::UnavailableError(absl::StrCat("cannot append to ", w.manifest_path()));
  return w;
}

absl::StatusOr<DatasetWriter> DatasetWriter::Create(const std::string& folder, const PinholeCamera& camera,
                                                    double pitch_rad, bool write_images) {
  return Resume(folder, camera, pitch_rad, write_images, {});  // a manifest with its header only
}

std::string DatasetWriter::FormatManifestRow(const CapturedImage& c, double pitch_rad) {
  Eigen::Quaterniond q(c.T_W_C.linear());
  q.normalize();
  if (q.w() < 0) q.coeffs() = -q.coeffs();
  const Eigen::Vector3d cam = c.T_W_C.translation();
  return absl::StrFormat("%u,%s,%.4f,%.6f,%.6f,%.6f,%.8f,%.8f,%.6f,%.6f,%.6f,%.10f,%.10f,%.10f,%.10f\n", c.image_id,
                         c.name, c.time_s, c.pose.position_m.x(), c.pose.position_m.y(), c.pose.position_m.z(),
                         c.pose.yaw_rad, pitch_rad, cam.x(), cam.y(), cam.z(), q.w(), q.x(), q.y(), q.z());
}

absl::StatusOr<CapturedImage> DatasetWriter::Add(double time_s, const Pose4& pose, const ColorImage* image) {
  CapturedImage c;
  c.image_id = static_cast<uint32_t>(images_.size() + 1);
  c.name = absl::StrFormat("%06u.png", c.image_id);
  c.time_s = time_s;
  c.pose = pose;
  c.T_W_C = CameraPoseInWorld(pose, pitch_rad_);
  if (write_images_) {
    if (image == nullptr) return absl::InvalidArgumentError("DatasetWriter::Add: no image to write");
    if (absl::Status s = WritePng(image_folder() + "/" + c.name, *image); !s.ok()) {
      return absl::UnavailableError(absl::StrCat("the dataset in ", folder_, " stops at ", images_.size(),
                                                 " images: ", s.message()));
    }
  }
  if (manifest_ == nullptr) return absl::FailedPreconditionError("DatasetWriter::Add after Finish");
  *manifest_ << FormatManifestRow(c, pitch_rad_);
  manifest_->flush();
  if (!*manifest_) {
    return absl::UnavailableError(absl::StrCat("the dataset in ", folder_, " stops at ", images_.size(),
                                               " images: cannot write ", manifest_path(), ": ",
                                               std::strerror(errno)));
  }
  images_.push_back(c);
  return c;
}

absl::Status DatasetWriter::Finish() {
  if (manifest_ != nullptr) {
    manifest_->close();
    const bool ok = !manifest_->fail();
    manifest_.reset();
    if (!ok) return absl::UnavailableError(absl::StrCat("cannot write ", manifest_path()));
  }
  ColmapModel model;
  model.cameras.push_back(PinholeColmapCamera(1, camera_));
  for (const CapturedImage& c : images_) model.images.push_back(ColmapImage::FromPose(c.image_id, 1, c.name, c.T_W_C));
  return WriteColmapText(colmap_folder(), model);
}

absl::StatusOr<std::vector<ManifestRow>> ReadManifest(const std::string& path, bool drop_torn_tail) {
  std::ifstream in(path);
  if (!in) return absl::NotFoundError(absl::StrCat("cannot read ", path));
  std::vector<ManifestRow> rows;
  std::string line;
  int n = 0;
  while (std::getline(in, line)) {
    ++n;
    if (drop_torn_tail && in.eof()) break;  // no newline after it: cut short
    if (n == 1 || line.empty()) continue;  // header
    std::vector<std::string> f = absl::StrSplit(line, ',');
    if (f.size() != 15) return absl::DataLossError(absl::StrCat(path, ":", n, ": expected 15 fields, got ", f.size()));
    ManifestRow r;
    std::vector<double> v;
    for (std::size_t i = 2; i < f.size(); ++i) {
      char* end = nullptr;
      v.push_back(std::strtod(f[i].c_str(), &end));
      if (end == f[i].c_str() || *end != '\0') {
        return absl::DataLossError(absl::StrCat(path, ":", n, ": field ", i + 1, " is not a number"));
      }
    }
    if (!absl::SimpleAtoi(f[0], &r.image_id)) {
      return absl::DataLossError(absl::StrCat(path, ":", n, ": image_id is not a number"));
    }
    r.name = f[1];
    r.line = line;
    r.time_s = v[0];
    r.pose.position_m = {v[1], v[2], v[3]};
    r.pose.yaw_rad = v[4];
    r.camera_center_m = {v[6], v[7], v[8]};
    r.q_W_C = Eigen::Quaterniond(v[9], v[10], v[11], v[12]);
    rows.push_back(std::move(r));
  }
  return rows;
}

}  // namespace predrecon::client
