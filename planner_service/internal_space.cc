#include "planner_service/internal_space.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>

#include <Eigen/Geometry>

#include "absl/container/flat_hash_set.h"

namespace predrecon::planner {
namespace {

using Clock = std::chrono::steady_clock;

double Ms(Clock::time_point a, Clock::time_point b) { return std::chrono::duration<double, std::milli>(b - a).count(); }

int64_t VoxelKey(const Eigen::Vector3f& p, double voxel) {
  const Eigen::Vector3i c = (p.cast<double>() / voxel).array().floor().cast<int>();
  return (int64_t{c.x() & 0x1fffff} << 42) | (int64_t{c.y() & 0x1fffff} << 21) | int64_t{c.z() & 0x1fffff};
}

// One point per voxel of `voxel` metres (the first one met): indices into `points`.
std::vector<int> VoxelSample(const std::vector<Eigen::Vector3f>& points, double voxel) {
  absl::flat_hash_set<int64_t> taken;
  taken.reserve(points.size() / 2);
  std::vector<int> out;
  for (std::size_t i = 0; i < points.size(); ++i)
    if (taken.insert(VoxelKey(points[i], voxel)).second) out.push_back(static_cast<int>(i));
  return out;
}

// A pinhole view of the surface from a virtual viewpoint, with the depth
// (along the optical axis) of that viewpoint's GHPR surface per pixel.
struct DepthView {
  Eigen::Vector3d center_W;
  Eigen::Matrix3d R_C_W;  // rows: camera x, y, z (z = optical axis) in W
  double focal_px = 1.0;
  int px = 0;
  std::vector<float> depth;  // +inf: nothing there

  DepthView(const Eigen::Vector3d& center, const Eigen::Vector3d& target, double radius, int image_px)
      : center_W(center), px(image_px), depth(static_cast<std::size_t>(image_px) * image_px,
                                             std::numeric_limits<float>::infinity()) {
    const Eigen::Vector3d forward = (target - center).normalized();
    const Eigen::Vector3d up = std::abs(forward.z()) > 0.9 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitZ();
    const Eigen::Vector3d x = forward.cross(up).normalized();
    const Eigen::Vector3d y = forward.cross(x);
    R_C_W.row(0) = x.transpose();
    R_C_W.row(1) = y.transpose();
    R_C_W.row(2) = forward.transpose();
    const double distance = (target - center).norm();
    const double half_angle = std::asin(std::min(0.99, radius / distance));
    focal_px = 0.5 * px / std::tan(half_angle) * 0.98;
  }

  // Pixel coordinates and depth of `p`; false behind the camera.
  bool Project(const Eigen::Vector3d& p, double* u, double* v, double* z) const {
    const Eigen::Vector3d q = R_C_W * (p - center_W);
    if (q.z() <= 1e-6) return false;
    *u = focal_px * q.x() / q.z() + 0.5 * px;
    *v = focal_px * q.y() / q.z() + 0.5 * px;
    *z = q.z();
    return true;
  }

  // Z-buffers one triangle (perspective-correct depth).
  void Rasterize(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
    double u[3], v[3], z[3];
    if (!Project(a, &u[0], &v[0], &z[0]) || !Project(b, &u[1], &v[1], &z[1]) || !Project(c, &u[2], &v[2], &z[2])) {
      return;
    }
    const double area = (u[1] - u[0]) * (v[2] - v[0]) - (u[2] - u[0]) * (v[1] - v[0]);
    if (std::abs(area) < 1e-12) return;
    const int x0 = std::max(0, static_cast<int>(std::floor(std::min({u[0], u[1], u[2]}))));
    const int x1 = std::min(px - 1, static_cast<int>(std::floor(std::max({u[0], u[1], u[2]}))));
    const int y0 = std::max(0, static_cast<int>(std::floor(std::min({v[0], v[1], v[2]}))));
    const int y1 = std::min(px - 1, static_cast<int>(std::floor(std::max({v[0], v[1], v[2]}))));
    const double inv_area = 1.0 / area, eps = -1e-9;
    for (int y = y0; y <= y1; ++y) {
      const double pv = y + 0.5;
      for (int x = x0; x <= x1; ++x) {
        const double pu = x + 0.5;
        const double w0 = ((u[1] - pu) * (v[2] - pv) - (u[2] - pu) * (v[1] - pv)) * inv_area;
        const double w1 = ((u[2] - pu) * (v[0] - pv) - (u[0] - pu) * (v[2] - pv)) * inv_area;
        const double w2 = 1.0 - w0 - w1;
        if (w0 < eps || w1 < eps || w2 < eps) continue;
        const float d = static_cast<float>(1.0 / (w0 / z[0] + w1 / z[1] + w2 / z[2]));
        float& cell = depth[static_cast<std::size_t>(y) * px + x];
        cell = std::min(cell, d);
      }
    }
  }

  // Whether the point at `q` (camera frame) lies behind the surface, or
  // less than `band` in front of it.
  bool HiddenInCamera(const Eigen::Vector3d& q, float band) const {
    if (q.z() <= 1e-6) return false;
    const double u = focal_px * q.x() / q.z() + 0.5 * px, v = focal_px * q.y() / q.z() + 0.5 * px;
    if (!(u >= 0 && v >= 0 && u < px && v < px)) return false;
    const int x = static_cast<int>(u), y = static_cast<int>(v);
    return static_cast<float>(q.z()) > depth[static_cast<std::size_t>(y) * px + x] - band;  // false against +inf
  }
};

}  // namespace

absl::Status InternalSpaceOptions::Validate() const {
  if (!(cell_m > 0.01 && cell_m <= 10.0)) return absl::InvalidArgumentError("cell_m: must be in (0.01, 10] m");
  if (max_points < 16) return absl::InvalidArgumentError("max_points: must be >= 16");
  if (ring_views < 0 || ring_views > 64) return absl::InvalidArgumentError("ring_views: must be in [0, 64]");
  if (ring_views + (view_from_above ? 1 : 0) < 1) {
    return absl::InvalidArgumentError("ring_views, view_from_above: need at least one view");
  }
  if (!(view_distance > 1.05 && view_distance <= 100.0)) {
    return absl::InvalidArgumentError("view_distance: must be in (1.05, 100] bounding radii");
  }
  if (image_px < 8 || image_px > 4096) return absl::InvalidArgumentError("image_px: must be in [8, 4096]");
  if (!(clearance_m >= 0.0 && clearance_m <= 5.0)) return absl::InvalidArgumentError("clearance_m: must be in [0, 5] m");
  return ghpr.Validate();
}

InternalSpace::InternalSpace(const std::vector<Eigen::Vector3f>& surface_m, double cell_m) {
  InternalSpaceOptions options;
  options.cell_m = cell_m;
  auto built = Build(surface_m, options);
  if (built.ok()) *this = *std::move(built);
  cell_ = cell_m;
}

absl::StatusOr<InternalSpace> InternalSpace::Build(const std::vector<Eigen::Vector3f>& surface_m,
                                                   const InternalSpaceOptions& options) {
  if (absl::Status s = options.Validate(); !s.ok()) return s;
  InternalSpace out;
  out.cell_ = options.cell_m;
  out.clearance_ = options.clearance_m;
  InternalSpaceStats& stats = out.stats_;
  stats.input_points = static_cast<int>(surface_m.size());
  if (surface_m.size() < 4) return out;

  // 1. Down-sampling to at most max_points, one point per voxel; the first
  //    voxel size takes the bounding box's faces as the surface's area.
  auto t = Clock::now();
  Eigen::Vector3d in_lo = surface_m.front().cast<double>(), in_hi = in_lo;
  for (const Eigen::Vector3f& p : surface_m) {
    in_lo = in_lo.cwiseMin(p.cast<double>());
    in_hi = in_hi.cwiseMax(p.cast<double>());
  }
  const Eigen::Vector3d in_size = in_hi - in_lo;
  const double area = 2.0 * (in_size.x() * in_size.y() + in_size.y() * in_size.z() + in_size.z() * in_size.x());
  double voxel = std::max(0.02, std::sqrt(area / options.max_points));
  std::vector<int> keep;
  if (static_cast<int>(surface_m.size()) <= options.max_points) {
    keep.resize(surface_m.size());
    for (std::size_t i = 0; i < keep.size(); ++i) keep[i] = static_cast<int>(i);
    voxel = 0.0;
  } else {
    // The count goes about with 1 / voxel^2: grow the voxel until at most
    // max_points remain; shrink it (twice at most) while far fewer do.
    double kept_voxel = 0.0;
    for (int round = 0, shrinks = 0; round < 12; ++round) {
      std::vector<int> sample = VoxelSample(surface_m, voxel);
      const double ratio = static_cast<double>(sample.size()) / options.max_points;
      if (ratio > 1.0) {
        voxel *= std::max(1.05, std::sqrt(ratio) * 1.02);
        continue;
      }
      keep = std::move(sample);
      kept_voxel = voxel;
      if (ratio > 0.6 || shrinks++ == 2) break;
      voxel *= std::sqrt(ratio / 0.9);
    }
    if (keep.empty()) {  // twelve rounds too many: a last, certain one
      voxel *= 4.0;
      keep = VoxelSample(surface_m, voxel);
      kept_voxel = voxel;
    }
    voxel = kept_voxel;
  }
  std::vector<Eigen::Vector3f> points;
  points.reserve(keep.size());
  for (int i : keep) points.push_back(surface_m[i]);
  stats.sampled_points = static_cast<int>(points.size());
  stats.sample_voxel_m = voxel;
  Eigen::Vector3d lo = points.front().cast<double>(), hi = lo;
  for (const Eigen::Vector3f& p : points) {
    lo = lo.cwiseMin(p.cast<double>());
    hi = hi.cwiseMax(p.cast<double>());
  }
  const Eigen::Vector3d center = 0.5 * (lo + hi);
  const double radius = 0.5 * (hi - lo).norm() + options.cell_m;
  stats.sample_ms = Ms(t, Clock::now());

  // 2. + 3. GHPR from every view, and its visible surface as a depth image.
  std::vector<Eigen::Vector3d> centers;
  const double distance = options.view_distance * radius;
  if (options.view_from_above) centers.push_back(center + Eigen::Vector3d(0, 0, distance));
  for (int k = 0; k < options.ring_views; ++k) {
    const double a = 2.0 * M_PI * k / options.ring_views;
    centers.push_back(center + distance * Eigen::Vector3d(std::cos(a), std::sin(a), 0.0));
  }
  std::vector<DepthView> views;
  std::vector<uint8_t> visible(points.size(), 0);
  for (const Eigen::Vector3d& c : centers) {
    t = Clock::now();
    auto ghpr = Ghpr(points, c, options.ghpr);
    if (!ghpr.ok()) return ghpr.status();
    stats.ghpr_ms += Ms(t, Clock::now());
    t = Clock::now();
    for (std::size_t i = 0; i < points.size(); ++i) visible[i] |= ghpr->visible[i];
    DepthView& view = views.emplace_back(c, center, radius, options.image_px);
    for (const auto& tri : ghpr->triangles) {
      view.Rasterize(points[tri[0]].cast<double>(), points[tri[1]].cast<double>(), points[tri[2]].cast<double>());
    }
    stats.raster_ms += Ms(t, Clock::now());
  }
  stats.views = static_cast<int>(views.size());
  for (std::size_t i = 0; i < points.size(); ++i)
    if (visible[i]) out.visible_.push_back(points[i]);
  stats.visible_points = static_cast<int>(out.visible_.size());

  // 4. The grid: internal where every view has the cell behind its surface.
  //    First on a lattice at every other cell corner (camera coordinates
  //    advance by a constant step along x; the view that saw the previous
  //    point is asked first, since outside points are mostly seen by the same
  //    view as their neighbour); a cell whose 8 surrounding lattice points
  //    agree takes their answer, the others (about a cell's depth around the
  //    boundary of S_I) are tested themselves. Parts of S_I thinner than two
  //    cells between lattice points can be missed; the visible points' own
  //    cells are added below.
  t = Clock::now();
  const double cell = options.cell_m;
  // The grid reaches a cell and the clearance beyond the points.
  const double margin = cell * (1 + std::ceil(options.clearance_m / cell));
  out.origin_ = ((lo.array() - margin) / cell).floor().matrix() * cell;
  const Eigen::Vector3d extent = hi + Eigen::Vector3d::Constant(margin + cell) - out.origin_;
  out.size_ = (extent / cell).array().ceil().cast<int>().max(1).matrix();
  const Eigen::Vector3i& n = out.size_;
  out.flags_.assign(static_cast<std::size_t>(n.x()) * n.y() * n.z(), 0);
  auto index = [&n](int x, int y, int z) { return (static_cast<std::size_t>(z) * n.y() + y) * n.x() + x; };
  const float band = static_cast<float>(0.5 * cell);
  const int view_count = static_cast<int>(views.size());
  int first = 0;
  // Whether every view has the point at camera coordinates q[k] hidden.
  auto hidden_in_all = [&](const std::vector<Eigen::Vector3d>& q) {
    for (int j = 0; j < view_count; ++j) {
      const int k = (first + j) % view_count;
      if (!views[k].HiddenInCamera(q[k], band)) {
        first = k;
        return false;
      }
    }
    return true;
  };
  std::vector<Eigen::Vector3d> q(view_count), q_step(view_count);
  for (int k = 0; k < view_count; ++k) q_step[k] = views[k].R_C_W.col(0) * (2 * cell);
  // Lattice points at fine corners 0, 2, 4, ...: cell x reads lattice points
  // x / 2 and x / 2 + 1, so the last cell (n - 1) needs (n - 1) / 2 + 2 of
  // them. (n / 2 + 1 read one past the end for odd n: a server crash.)
  const Eigen::Vector3i m = (n.array() - 1) / 2 + 2;
  std::vector<uint8_t> lattice(static_cast<std::size_t>(m.x()) * m.y() * m.z(), 0);
  auto lattice_index = [&m](int x, int y, int z) { return (static_cast<std::size_t>(z) * m.y() + y) * m.x() + x; };
  for (int z = 0; z < m.z(); ++z)
    for (int y = 0; y < m.y(); ++y) {
      const Eigen::Vector3d p0 = out.origin_ + Eigen::Vector3d(0, y, z) * (2 * cell);
      for (int k = 0; k < view_count; ++k) q[k] = views[k].R_C_W * (p0 - views[k].center_W);
      for (int x = 0; x < m.x(); ++x) {
        lattice[lattice_index(x, y, z)] = hidden_in_all(q);
        for (int k = 0; k < view_count; ++k) q[k] += q_step[k];
      }
    }
  for (int z = 0; z < n.z(); ++z)
    for (int y = 0; y < n.y(); ++y)
      for (int x = 0; x < n.x(); ++x) {
        int votes = 0;
        for (int c = 0; c < 8; ++c) votes += lattice[lattice_index(x / 2 + (c & 1), y / 2 + (c >> 1 & 1), z / 2 + (c >> 2))];
        bool hidden = votes == 8;
        if (votes != 0 && votes != 8) {
          const Eigen::Vector3d p = out.origin_ + (Eigen::Vector3d(x, y, z) + Eigen::Vector3d::Constant(0.5)) * cell;
          for (int k = 0; k < view_count; ++k) q[k] = views[k].R_C_W * (p - views[k].center_W);
          hidden = hidden_in_all(q);
          ++stats.tested_cells;
        }
        if (hidden) {
          out.flags_[index(x, y, z)] = kContains;
          ++stats.internal_cells;
        }
      }
  // The visible points' own cells.
  for (const Eigen::Vector3f& pf : out.visible_) {
    const Eigen::Vector3i c = ((pf.cast<double>() - out.origin_) / cell).array().floor().cast<int>();
    if ((c.array() < 0).any() || (c.array() >= n.array()).any()) continue;
    out.flags_[index(c.x(), c.y(), c.z())] |= kContains;
  }
  // The shell of S_I: its cells next to a cell outside it.
  std::vector<int64_t> shell;
  for (int z = 0; z < n.z(); ++z)
    for (int y = 0; y < n.y(); ++y)
      for (int x = 0; x < n.x(); ++x) {
        if (!(out.flags_[index(x, y, z)] & kContains)) continue;
        bool edge = x == 0 || y == 0 || z == 0 || x == n.x() - 1 || y == n.y() - 1 || z == n.z() - 1;
        for (int a = 0; a < 3 && !edge; ++a)
          for (int s : {-1, 1}) {
            Eigen::Vector3i q(x, y, z);
            q[a] += s;
            if (!(out.flags_[index(q.x(), q.y(), q.z())] & kContains)) edge = true;
          }
        if (edge) shell.push_back(static_cast<int64_t>(index(x, y, z)));
      }
  for (int64_t i : shell) out.flags_[i] |= kSurface;
  for (const Eigen::Vector3f& pf : out.visible_) {
    const Eigen::Vector3i c = ((pf.cast<double>() - out.origin_) / cell).array().floor().cast<int>();
    if ((c.array() < 0).any() || (c.array() >= n.array()).any()) continue;
    out.flags_[index(c.x(), c.y(), c.z())] |= kSurface;
  }
  // The clearance: every cell whose box comes within clearance_m of a shell
  // cell's box.
  std::vector<Eigen::Vector3i> ball;
  const int reach = static_cast<int>(std::ceil(options.clearance_m / cell));
  for (int dz = -reach - 1; dz <= reach + 1; ++dz)
    for (int dy = -reach - 1; dy <= reach + 1; ++dy)
      for (int dx = -reach - 1; dx <= reach + 1; ++dx) {
        const Eigen::Vector3d gap = (Eigen::Vector3d(std::abs(dx), std::abs(dy), std::abs(dz)).array() - 1.0).max(0.0);
        if (gap.norm() * cell <= options.clearance_m + 1e-9) ball.emplace_back(dx, dy, dz);
      }
  for (std::size_t i = 0; i < out.flags_.size(); ++i)
    if (out.flags_[i] & kContains) out.flags_[i] |= kNear;
  for (int64_t i : shell) {
    const int x = static_cast<int>(i % n.x()), y = static_cast<int>(i / n.x() % n.y()),
              z = static_cast<int>(i / (static_cast<int64_t>(n.x()) * n.y()));
    for (const Eigen::Vector3i& d : ball) {
      const int u = x + d.x(), v = y + d.y(), w = z + d.z();
      if (u < 0 || v < 0 || w < 0 || u >= n.x() || v >= n.y() || w >= n.z()) continue;
      out.flags_[index(u, v, w)] |= kNear;
    }
  }
  stats.grid_ms = Ms(t, Clock::now());
  return out;
}

}  // namespace predrecon::planner
