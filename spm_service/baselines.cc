#include "spm_service/baselines.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include <Eigen/Eigenvalues>

#include "absl/container/flat_hash_map.h"

namespace predrecon::spm {
namespace {

int64_t CellKey(const Eigen::Vector3f& p, float cell) {
  const Eigen::Vector3i c = (p / cell).array().floor().cast<int>();
  return (int64_t{c.x() & 0x1fffff} << 42) | (int64_t{c.y() & 0x1fffff} << 21) | int64_t{c.z() & 0x1fffff};
}

// The input's occupied cells of side `radius`, each with a surface normal
// (PCA of the points in it and its 26 neighbours) oriented away from the
// input's centroid: "near the input" is "in an occupied cell whose surface
// faces the same way".
class Support {
 public:
  Support(const std::vector<Eigen::Vector3f>& points, float radius) : cell_(radius) {
    Eigen::Vector3f centroid = Eigen::Vector3f::Zero();
    absl::flat_hash_map<int64_t, std::vector<int>> members;
    for (std::size_t i = 0; i < points.size(); ++i) {
      members[CellKey(points[i], cell_)].push_back(static_cast<int>(i));
      centroid += points[i];
    }
    centroid /= std::max<std::size_t>(points.size(), 1);
    for (const auto& [key, list] : members) {
      const Eigen::Vector3i c = (points[list.front()] / cell_).array().floor().cast<int>();
      Eigen::Vector3f mean = Eigen::Vector3f::Zero();
      Eigen::Matrix3f scatter = Eigen::Matrix3f::Zero();
      int n = 0;
      for (int dz = -1; dz <= 1; ++dz)
        for (int dy = -1; dy <= 1; ++dy)
          for (int dx = -1; dx <= 1; ++dx) {
            auto it = members.find(Key(c + Eigen::Vector3i(dx, dy, dz)));
            if (it == members.end()) continue;
            for (int i : it->second) {
              mean += points[i];
              scatter += points[i] * points[i].transpose();
              ++n;
            }
          }
      mean /= n;
      scatter = scatter / n - mean * mean.transpose();
      Eigen::SelfAdjointEigenSolver<Eigen::Matrix3f> eig(scatter);
      Eigen::Vector3f normal = eig.eigenvectors().col(0);
      if (normal.dot(mean - centroid) < 0.0f) normal = -normal;
      normals_[key] = normal;
    }
  }
  // The oriented normal of the cell holding p, or nullptr.
  const Eigen::Vector3f* Normal(const Eigen::Vector3f& p) const {
    auto it = normals_.find(CellKey(p, cell_));
    return it == normals_.end() ? nullptr : &it->second;
  }
  // Whether p, with (reflected) normal n, lands on input surface facing the same way.
  bool Near(const Eigen::Vector3f& p, const Eigen::Vector3f& n) const {
    const Eigen::Vector3f* m = Normal(p);
    return m != nullptr && m->dot(n) > 0.5f;
  }

 private:
  static int64_t Key(const Eigen::Vector3i& c) {
    return (int64_t{c.x() & 0x1fffff} << 42) | (int64_t{c.y() & 0x1fffff} << 21) | int64_t{c.z() & 0x1fffff};
  }
  float cell_;
  absl::flat_hash_map<int64_t, Eigen::Vector3f> normals_;
};

Eigen::Vector3f Reflect(const Eigen::Vector3f& p, const Eigen::Vector3f& n, float d) {
  return p - 2.0f * (n.dot(p) - d) * n;
}

struct Plane {
  Eigen::Vector3f normal = Eigen::Vector3f::UnitX();
  float offset = 0.0f;
  bool found = false;
};

// The best plane with one of `normals`, scored on `probe` against `support`:
// reflected points that land inside the input's bounding box (expanded by
// the support radius) are where the input would show them if the building
// were symmetric about the plane, so their agreement is the score; points
// landing outside are the completion.
Plane BestPlane(const std::vector<Eigen::Vector3f>& points, const std::vector<Eigen::Vector3f>& probe,
                const std::vector<Eigen::Vector3f>& normals, const Support& support, const MirrorOptions& options) {
  Eigen::Vector3f box_lo = Eigen::Vector3f::Constant(std::numeric_limits<float>::max()), box_hi = -box_lo;
  for (const Eigen::Vector3f& p : points) {
    box_lo = box_lo.cwiseMin(p);
    box_hi = box_hi.cwiseMax(p);
  }
  const Eigen::Vector3f pad = Eigen::Vector3f::Constant(static_cast<float>(options.support_radius_m));
  box_lo -= pad;
  box_hi += pad;
  Plane best;
  double best_score = -1.0;
  for (const Eigen::Vector3f& n : normals) {
    float lo = std::numeric_limits<float>::max(), hi = std::numeric_limits<float>::lowest();
    for (const Eigen::Vector3f& p : points) {
      lo = std::min(lo, n.dot(p));
      hi = std::max(hi, n.dot(p));
    }
    for (int k = 0; k < options.offset_steps; ++k) {
      const float d = options.offset_steps == 1 ? 0.5f * (lo + hi) : lo + (hi - lo) * k / (options.offset_steps - 1);
      int64_t inside = 0, agree = 0, novel = 0;
      for (const Eigen::Vector3f& p : probe) {
        const Eigen::Vector3f q = Reflect(p, n, d);
        if ((q.array() >= box_lo.array()).all() && (q.array() <= box_hi.array()).all()) {
          ++inside;
          const Eigen::Vector3f* normal = support.Normal(p);
          if (normal != nullptr) agree += support.Near(q, *normal - 2.0f * normal->dot(n) * n);
        } else {
          ++novel;
        }
      }
      const double m = static_cast<double>(probe.size());
      if (novel < options.min_novelty * m || inside < options.min_overlap * m) continue;
      const double score = static_cast<double>(agree) / inside;
      if (score > best_score) {
        best_score = score;
        best = {n, d, true};
      }
    }
  }
  return best;
}

std::vector<Eigen::Vector3f> Subsample(const std::vector<Eigen::Vector3f>& points, int n, std::mt19937_64& rng) {
  if (static_cast<int>(points.size()) <= n) return points;
  std::vector<Eigen::Vector3f> out(points);
  std::shuffle(out.begin(), out.end(), rng);
  out.resize(n);
  return out;
}

}  // namespace

PointCloud3f MirrorCompletion(const PointCloud3f& input_m, const MirrorOptions& options) {
  PointCloud3f out;
  out.points_m = input_m.points_m;
  if (input_m.empty()) return out;
  std::mt19937_64 rng(options.seed);
  std::vector<Eigen::Vector3f> normals;
  for (int k = 0; k < options.angle_steps; ++k) {
    const double a = M_PI * k / options.angle_steps;
    normals.emplace_back(std::cos(a), std::sin(a), 0.0f);
  }
  const float radius = static_cast<float>(options.support_radius_m);
  {
    const Support support(out.points_m, radius);
    const Plane first = BestPlane(out.points_m, Subsample(out.points_m, options.probe_points, rng), normals, support,
                                  options);
    if (!first.found) return out;
    const std::size_t n = out.points_m.size();
    for (std::size_t i = 0; i < n; ++i) out.points_m.push_back(Reflect(out.points_m[i], first.normal, first.offset));
    normals = {Eigen::Vector3f(-first.normal.y(), first.normal.x(), 0.0f)};
  }
  const Support support(out.points_m, radius);
  const Plane second =
      BestPlane(out.points_m, Subsample(out.points_m, options.probe_points, rng), normals, support, options);
  if (!second.found) return out;
  const std::size_t n = out.points_m.size();
  for (std::size_t i = 0; i < n; ++i) out.points_m.push_back(Reflect(out.points_m[i], second.normal, second.offset));
  return out;
}

PointCloud3f BoxCompletion(const PointCloud3f& input_m, const BoxOptions& options) {
  PointCloud3f out;
  out.points_m = input_m.points_m;
  if (input_m.empty()) return out;
  // Minimum-area footprint rectangle: rotate by -a, take the extent.
  double best_area = std::numeric_limits<double>::max(), best_a = 0.0;
  Eigen::Vector2d best_lo, best_hi;
  float z_lo = std::numeric_limits<float>::max(), z_hi = std::numeric_limits<float>::lowest();
  for (const Eigen::Vector3f& p : input_m.points_m) {
    z_lo = std::min(z_lo, p.z());
    z_hi = std::max(z_hi, p.z());
  }
  auto try_angle = [&](double a) {
    const double c = std::cos(a), s = std::sin(a);
    Eigen::Vector2d lo = Eigen::Vector2d::Constant(std::numeric_limits<double>::max()), hi = -lo;
    for (const Eigen::Vector3f& p : input_m.points_m) {
      const Eigen::Vector2d q(c * p.x() + s * p.y(), -s * p.x() + c * p.y());
      lo = lo.cwiseMin(q);
      hi = hi.cwiseMax(q);
    }
    const double area = (hi - lo).prod();
    if (area < best_area) {
      best_area = area;
      best_a = a;
      best_lo = lo;
      best_hi = hi;
    }
  };
  // A coarse sweep over [0, 90) degrees, then a fine one around its best.
  const double step = options.angle_step_deg * M_PI / 180.0;
  const int steps = std::max(1, static_cast<int>(std::ceil(M_PI / 2.0 / step)));
  for (int k = 0; k < steps; ++k) try_angle(M_PI / 2.0 * k / steps);
  const double coarse = best_a;
  for (int k = -10; k <= 10; ++k) try_angle(coarse + step * k / 10.0);
  const double c = std::cos(best_a), s = std::sin(best_a);
  const Eigen::Vector2d size = best_hi - best_lo;
  const double h = z_hi - z_lo;
  // Faces: 4 walls (x-lo, x-hi: size.y * h; y-lo, y-hi: size.x * h) and the roof.
  const double areas[5] = {size.y() * h, size.y() * h, size.x() * h, size.x() * h, size.prod()};
  const double total = areas[0] + areas[1] + areas[2] + areas[3] + areas[4];
  if (!(total > 0.0)) return out;
  std::mt19937_64 rng(options.seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (int i = 0; i < options.samples; ++i) {
    double r = u(rng) * total;
    int face = 0;
    while (face < 4 && r >= areas[face]) r -= areas[face++];
    const double a = u(rng), b = u(rng);
    Eigen::Vector2d q;
    double z = z_lo + b * h;
    switch (face) {
      case 0: q = {best_lo.x(), best_lo.y() + a * size.y()}; break;
      case 1: q = {best_hi.x(), best_lo.y() + a * size.y()}; break;
      case 2: q = {best_lo.x() + a * size.x(), best_lo.y()}; break;
      case 3: q = {best_lo.x() + a * size.x(), best_hi.y()}; break;
      default: q = {best_lo.x() + a * size.x(), best_lo.y() + b * size.y()}; z = z_hi; break;
    }
    // Back to the world frame: rotate by +a.
    out.points_m.emplace_back(static_cast<float>(c * q.x() - s * q.y()), static_cast<float>(s * q.x() + c * q.y()),
                              static_cast<float>(z));
  }
  return out;
}

}  // namespace predrecon::spm
