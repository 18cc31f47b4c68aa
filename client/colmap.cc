// COLMAP text model writer and reader.
#include "client/colmap.h"

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"

namespace predrecon::client {
namespace {

absl::Status Unwritable(const std::string& path) {
  return absl::UnavailableError(absl::StrCat("cannot write ", path));
}

}  // namespace

Eigen::Isometry3d ColmapImage::T_W_C() const {
  Eigen::Isometry3d T_C_W = Eigen::Isometry3d::Identity();
  T_C_W.linear() = q_C_W.normalized().toRotationMatrix();
  T_C_W.translation() = t_C_W;
  return T_C_W.inverse();
}

ColmapImage ColmapImage::FromPose(uint32_t image_id, uint32_t camera_id, std::string name,
                                  const Eigen::Isometry3d& T_W_C) {
  ColmapImage image;
  image.image_id = image_id;
  image.camera_id = camera_id;
  image.name = std::move(name);
  const Eigen::Matrix3d R_C_W = T_W_C.linear().transpose();
  Eigen::Quaterniond q(R_C_W);
  q.normalize();
  if (q.w() < 0) q.coeffs() = -q.coeffs();
  image.q_C_W = q;
  image.t_C_W = -(R_C_W * T_W_C.translation());
  return image;
}

ColmapCamera PinholeColmapCamera(uint32_t camera_id, const PinholeCamera& camera) {
  ColmapCamera c;
  c.camera_id = camera_id;
  c.model = "PINHOLE";
  c.width_px = camera.width_px;
  c.height_px = camera.height_px;
  c.params = {camera.fx, camera.fy, camera.cx, camera.cy};
  return c;
}

absl::Status WriteColmapText(const std::string& folder, const ColmapModel& model) {
  std::error_code ec;
  std::filesystem::create_directories(folder, ec);
  if (ec) return absl::UnavailableError(absl::StrCat("cannot create ", folder, ": ", ec.message()));
  {
    const std::string path = folder + "/cameras.txt";
    std::ofstream out(path);
    if (!out) return Unwritable(path);
    out << "# Camera list with one line of data per camera:\n"
        << "#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]\n"
        << "# Number of cameras: " << model.cameras.size() << "\n";
    for (const ColmapCamera& c : model.cameras) {
      out << c.camera_id << " " << c.model << " " << c.width_px << " " << c.height_px;
      for (double p : c.params) out << absl::StrFormat(" %.10g", p);
      out << "\n";
    }
    if (!out) return Unwritable(path);
  }
  {
    const std::string path = folder + "/images.txt";
    std::ofstream out(path);
    if (!out) return Unwritable(path);
    out << "# Image list with two lines of data per image:\n"
        << "#   IMAGE_ID, QW, QX, QY, QZ, TX, TY, TZ, CAMERA_ID, NAME\n"
        << "#   POINTS2D[] as (X, Y, POINT3D_ID)\n"
        << "# Number of images: " << model.images.size() << ", mean observations per image: 0\n";
    for (const ColmapImage& im : model.images) {
      out << absl::StrFormat("%u %.12g %.12g %.12g %.12g %.12g %.12g %.12g %u %s\n", im.image_id, im.q_C_W.w(),
                             im.q_C_W.x(), im.q_C_W.y(), im.q_C_W.z(), im.t_C_W.x(), im.t_C_W.y(), im.t_C_W.z(),
                             im.camera_id, im.name);
      out << "\n";  // no 2-D points: the poses are known, points come from triangulation
    }
    if (!out) return Unwritable(path);
  }
  {
    const std::string path = folder + "/points3D.txt";
    std::ofstream out(path);
    if (!out) return Unwritable(path);
    out << "# 3D point list with one line of data per point:\n"
        << "#   POINT3D_ID, X, Y, Z, R, G, B, ERROR, TRACK[] as (IMAGE_ID, POINT2D_IDX)\n"
        << "# Number of points: 0, mean track length: 0\n";
    if (!out) return Unwritable(path);
  }
  return absl::OkStatus();
}

absl::StatusOr<ColmapModel> ReadColmapText(const std::string& folder) {
  ColmapModel model;
  auto bad = [](const std::string& path, int line, const std::string& what) {
    return absl::DataLossError(absl::StrCat(path, ":", line, ": ", what));
  };
  {
    const std::string path = folder + "/cameras.txt";
    std::ifstream in(path);
    if (!in) return absl::NotFoundError(absl::StrCat("cannot read ", path));
    std::string line;
    int n = 0;
    while (std::getline(in, line)) {
      ++n;
      if (line.empty() || line[0] == '#') continue;
      std::istringstream s(line);
      ColmapCamera c;
      if (!(s >> c.camera_id >> c.model >> c.width_px >> c.height_px)) return bad(path, n, "expected CAMERA_ID MODEL WIDTH HEIGHT");
      double p;
      while (s >> p) c.params.push_back(p);
      if (!s.eof()) return bad(path, n, "a camera parameter is not a number");
      if (c.model == "PINHOLE" && c.params.size() != 4) return bad(path, n, "PINHOLE needs 4 parameters");
      model.cameras.push_back(std::move(c));
    }
  }
  {
    const std::string path = folder + "/images.txt";
    std::ifstream in(path);
    if (!in) return absl::NotFoundError(absl::StrCat("cannot read ", path));
    std::string line;
    int n = 0;
    bool expect_points = false;
    while (std::getline(in, line)) {
      ++n;
      if (expect_points) {  // the POINTS2D line, possibly empty
        expect_points = false;
        continue;
      }
      if (line.empty() || line[0] == '#') continue;
      std::istringstream s(line);
      ColmapImage im;
      double qw, qx, qy, qz;
      if (!(s >> im.image_id >> qw >> qx >> qy >> qz >> im.t_C_W.x() >> im.t_C_W.y() >> im.t_C_W.z() >>
            im.camera_id >> im.name)) {
        return bad(path, n, "expected IMAGE_ID QW QX QY QZ TX TY TZ CAMERA_ID NAME");
      }
      im.q_C_W = Eigen::Quaterniond(qw, qx, qy, qz);
      if (std::abs(im.q_C_W.norm() - 1.0) > 1e-6) return bad(path, n, "the quaternion is not a unit one");
      model.images.push_back(std::move(im));
      expect_points = true;
    }
  }
  return model;
}

}  // namespace predrecon::client
