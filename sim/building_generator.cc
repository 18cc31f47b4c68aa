// Procedural building generator: every part is a convex solid added by
// AddConvex, which orients each face away from the solid's centroid, so
// all parts are closed and wound outwards by construction.
#include "sim/building_generator.h"

#include <algorithm>
#include <cmath>
#include <random>

#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "core/status_macros.h"

namespace predrecon::sim {
namespace {

using Eigen::Vector3d;
constexpr uint16_t kWall = MaterialId(Material::kWall);
constexpr uint16_t kRoof = MaterialId(Material::kRoof);
constexpr uint16_t kWindow = MaterialId(Material::kWindow);
constexpr uint16_t kDoor = MaterialId(Material::kDoor);
constexpr uint16_t kTrim = MaterialId(Material::kTrim);

// Adds a convex solid given its vertices and its faces as polygons (any
// winding): each polygon is wound so its normal points away from the
// centroid of the vertices, then fan-triangulated.
void AddConvex(const std::vector<Vector3d>& verts, const std::vector<std::vector<int>>& faces,
               const std::vector<uint16_t>& materials, TriangleMesh* mesh) {
  Vector3d centroid = Vector3d::Zero();
  for (const auto& v : verts) centroid += v;
  centroid /= static_cast<double>(verts.size());
  const int base = static_cast<int>(mesh->vertices_m.size());
  mesh->vertices_m.insert(mesh->vertices_m.end(), verts.begin(), verts.end());
  for (std::size_t f = 0; f < faces.size(); ++f) {
    std::vector<int> poly = faces[f];
    Vector3d normal = Vector3d::Zero();  // Newell's method
    Vector3d face_centre = Vector3d::Zero();
    for (std::size_t i = 0; i < poly.size(); ++i) {
      const Vector3d& a = verts[poly[i]];
      const Vector3d& b = verts[poly[(i + 1) % poly.size()]];
      normal += a.cross(b);
      face_centre += a;
    }
    face_centre /= static_cast<double>(poly.size());
    if (normal.dot(face_centre - centroid) < 0) std::reverse(poly.begin(), poly.end());
    for (std::size_t i = 1; i + 1 < poly.size(); ++i) {
      mesh->AddTriangle(base + poly[0], base + poly[i], base + poly[i + 1], materials[f]);
    }
  }
}

void AddBox(const Vector3d& lo, const Vector3d& hi, uint16_t material, TriangleMesh* mesh) {
  std::vector<Vector3d> v;
  for (int i = 0; i < 8; ++i) {
    v.emplace_back((i & 1) ? hi.x() : lo.x(), (i & 2) ? hi.y() : lo.y(), (i & 4) ? hi.z() : lo.z());
  }
  AddConvex(v, {{0, 1, 3, 2}, {4, 5, 7, 6}, {0, 1, 5, 4}, {2, 3, 7, 6}, {0, 2, 6, 4}, {1, 3, 7, 5}},
            std::vector<uint16_t>(6, material), mesh);
}

// An axis-aligned rectangle in plan, metres.
struct Rect {
  double x0, y0, x1, y1;
  double length_x() const { return x1 - x0; }
  double length_y() const { return y1 - y0; }
  bool ridge_along_x() const { return length_x() >= length_y(); }
  Rect Expanded(double d) const { return {x0 - d, y0 - d, x1 + d, y1 + d}; }
  bool Contains(double x, double y, double margin) const {
    return x > x0 + margin && x < x1 - margin && y > y0 + margin && y < y1 - margin;
  }
};

// Maps (a along the ridge, b across it) to (x, y).
Vector3d Plan(const Rect& r, bool along_x, double a, double b, double z) {
  return along_x ? Vector3d(a, b, z) : Vector3d(b, a, z);
}

// Gable roof: a triangular prism on `r` at height z0 rising h; the gable
// ends are wall-coloured.
void AddGable(const Rect& r, double z0, double h, TriangleMesh* mesh) {
  const bool ax = r.ridge_along_x();
  const double a0 = ax ? r.x0 : r.y0, a1 = ax ? r.x1 : r.y1;
  const double b0 = ax ? r.y0 : r.x0, b1 = ax ? r.y1 : r.x1, bc = 0.5 * (b0 + b1);
  std::vector<Vector3d> v = {Plan(r, ax, a0, b0, z0), Plan(r, ax, a1, b0, z0), Plan(r, ax, a1, b1, z0),
                             Plan(r, ax, a0, b1, z0), Plan(r, ax, a0, bc, z0 + h), Plan(r, ax, a1, bc, z0 + h)};
  AddConvex(v, {{0, 1, 2, 3}, {0, 1, 5, 4}, {3, 2, 5, 4}, {0, 3, 4}, {1, 2, 5}},
            {kTrim, kRoof, kRoof, kWall, kWall}, mesh);
}

// Hip roof: slopes on all four sides, ridge along the long side.
void AddHip(const Rect& r, double z0, double h, uint16_t end_material, TriangleMesh* mesh) {
  const bool ax = r.ridge_along_x();
  const double a0 = ax ? r.x0 : r.y0, a1 = ax ? r.x1 : r.y1;
  const double b0 = ax ? r.y0 : r.x0, b1 = ax ? r.y1 : r.x1, bc = 0.5 * (b0 + b1);
  double inset = 0.5 * (b1 - b0);
  inset = std::min(inset, 0.5 * (a1 - a0) - 0.1);
  std::vector<Vector3d> v = {Plan(r, ax, a0, b0, z0), Plan(r, ax, a1, b0, z0), Plan(r, ax, a1, b1, z0),
                             Plan(r, ax, a0, b1, z0), Plan(r, ax, a0 + inset, bc, z0 + h),
                             Plan(r, ax, a1 - inset, bc, z0 + h)};
  AddConvex(v, {{0, 1, 2, 3}, {0, 1, 5, 4}, {3, 2, 5, 4}, {0, 3, 4}, {1, 2, 5}},
            {kTrim, kRoof, kRoof, end_material, end_material}, mesh);
}

// A frustum from rectangle `r` at z0 to `r` inset by `inset` at z0 + h.
void AddFrustum(const Rect& r, double z0, double h, double inset, uint16_t material, TriangleMesh* mesh) {
  const Rect t = r.Expanded(-inset);
  std::vector<Vector3d> v = {{r.x0, r.y0, z0},     {r.x1, r.y0, z0},     {r.x1, r.y1, z0},     {r.x0, r.y1, z0},
                             {t.x0, t.y0, z0 + h}, {t.x1, t.y0, z0 + h}, {t.x1, t.y1, z0 + h}, {t.x0, t.y1, z0 + h}};
  AddConvex(v, {{0, 1, 2, 3}, {4, 5, 6, 7}, {0, 1, 5, 4}, {1, 2, 6, 5}, {2, 3, 7, 6}, {3, 0, 4, 7}},
            {kTrim, material, material, material, material, material}, mesh);
}

constexpr int kRoundSegments = 20;

// A vertical cylinder (or a cone when r_top is 0) centred on (cx, cy).
void AddCylinder(double cx, double cy, double z0, double z1, double r0, double r_top, uint16_t side,
                 uint16_t caps, TriangleMesh* mesh) {
  std::vector<Vector3d> v;
  std::vector<std::vector<int>> faces;
  std::vector<uint16_t> mats;
  const int n = kRoundSegments;
  std::vector<int> bottom, top;
  for (int i = 0; i < n; ++i) {
    const double a = 2.0 * M_PI * i / n;
    v.emplace_back(cx + r0 * std::cos(a), cy + r0 * std::sin(a), z0);
    bottom.push_back(i);
  }
  if (r_top <= 0) {
    v.emplace_back(cx, cy, z1);
    for (int i = 0; i < n; ++i) {
      faces.push_back({i, (i + 1) % n, n});
      mats.push_back(side);
    }
  } else {
    for (int i = 0; i < n; ++i) {
      const double a = 2.0 * M_PI * i / n;
      v.emplace_back(cx + r_top * std::cos(a), cy + r_top * std::sin(a), z1);
      top.push_back(n + i);
    }
    for (int i = 0; i < n; ++i) {
      faces.push_back({i, (i + 1) % n, n + (i + 1) % n, n + i});
      mats.push_back(side);
    }
    faces.push_back(top);
    mats.push_back(caps);
  }
  faces.push_back(bottom);
  mats.push_back(caps);
  AddConvex(v, faces, mats, mesh);
}

// A hemisphere of radius r on the disc at (cx, cy, z0).
void AddDome(double cx, double cy, double z0, double r, uint16_t material, TriangleMesh* mesh) {
  const int n = kRoundSegments * 2;
  const int rings = 8;
  std::vector<Vector3d> v;
  std::vector<std::vector<int>> faces;
  for (int k = 0; k < rings; ++k) {
    const double el = 0.5 * M_PI * k / rings;
    for (int i = 0; i < n; ++i) {
      const double a = 2.0 * M_PI * i / n;
      v.emplace_back(cx + r * std::cos(el) * std::cos(a), cy + r * std::cos(el) * std::sin(a), z0 + r * std::sin(el));
    }
  }
  const int pole = static_cast<int>(v.size());
  v.emplace_back(cx, cy, z0 + r);
  std::vector<int> bottom;
  for (int i = 0; i < n; ++i) bottom.push_back(i);
  faces.push_back(bottom);
  for (int k = 0; k + 1 < rings; ++k) {
    for (int i = 0; i < n; ++i) {
      const int j = (i + 1) % n;
      // Split the quad: ring quads of a sphere are planar, but triangles
      // keep AddConvex's per-face orientation test exact.
      faces.push_back({k * n + i, k * n + j, (k + 1) * n + j});
      faces.push_back({k * n + i, (k + 1) * n + j, (k + 1) * n + i});
    }
  }
  for (int i = 0; i < n; ++i) faces.push_back({(rings - 1) * n + i, (rings - 1) * n + (i + 1) % n, pole});
  std::vector<uint16_t> mats(faces.size(), material);
  mats[0] = kTrim;
  AddConvex(v, faces, mats, mesh);
}

// One side of a wing: the wall plane and its outward direction in plan.
struct WallSide {
  Vector3d origin;   // a point of the wall plane at z = 0 (start of the side)
  Vector3d along;    // unit, horizontal, along the wall
  Vector3d outward;  // unit, horizontal, out of the building
  double length_m;
};

std::vector<WallSide> Sides(const Rect& r) {
  return {{{r.x0, r.y0, 0}, {1, 0, 0}, {0, -1, 0}, r.length_x()},
          {{r.x1, r.y0, 0}, {0, 1, 0}, {1, 0, 0}, r.length_y()},
          {{r.x0, r.y1, 0}, {1, 0, 0}, {0, 1, 0}, r.length_x()},
          {{r.x0, r.y0, 0}, {0, 1, 0}, {-1, 0, 0}, r.length_y()}};
}

// An axis-aligned box on a wall: `s` along the wall from u0 to u1, from z0
// to z1, from `depth_in` behind the wall plane to `depth_out` in front.
void AddWallBox(const WallSide& w, double u0, double u1, double z0, double z1, double depth_in, double depth_out,
                uint16_t material, TriangleMesh* mesh) {
  const Vector3d a = w.origin + w.along * u0 - w.outward * depth_in;
  const Vector3d b = w.origin + w.along * u1 + w.outward * depth_out;
  AddBox({std::min(a.x(), b.x()), std::min(a.y(), b.y()), z0}, {std::max(a.x(), b.x()), std::max(a.y(), b.y()), z1},
         material, mesh);
}

void AddWindow(const WallSide& w, double u, double z0, double width, double height, TriangleMesh* mesh) {
  const double h = 0.5 * width;
  AddWallBox(w, u - h - 0.09, u + h + 0.09, z0 - 0.09, z0 + height + 0.09, 0.05, 0.04, kTrim, mesh);
  AddWallBox(w, u - h, u + h, z0, z0 + height, 0.05, 0.07, kWindow, mesh);
  AddWallBox(w, u - h - 0.16, u + h + 0.16, z0 - 0.17, z0 - 0.09, 0.05, 0.14, kTrim, mesh);  // sill
}

// A door (with its frame) standing on the floor at height z0.
void AddDoor(const WallSide& w, double u, double z0, double width, double height, TriangleMesh* mesh) {
  const double h = 0.5 * width;
  AddWallBox(w, u - h - 0.12, u + h + 0.12, z0, z0 + height + 0.12, 0.05, 0.05, kTrim, mesh);
  AddWallBox(w, u - h, u + h, z0, z0 + height, 0.05, 0.08, kDoor, mesh);
}

struct Layout {
  std::vector<Rect> wings;  // wings[0] is the main block
  Rect annex{0, 0, 0, 0};
  bool has_annex = false;
  std::vector<Vector3d> towers;  // centres at z = 0
};

constexpr double kOverlap = 0.5;

Layout MakeLayout(const BuildingSpec& s) {
  Layout l;
  const double L = s.length_m, W = s.width_m, w = s.wing_width_m;
  const double x0 = -0.5 * L, x1 = 0.5 * L, y0 = -0.5 * W, y1 = 0.5 * W;
  switch (s.footprint) {
    case Footprint::kRectangle:
      l.wings = {{x0, y0, x1, y1}};
      break;
    // Wings overlap their neighbours by kOverlap instead of sharing wall
    // planes, so no two walls (and their windows) coincide.
    case Footprint::kL:
      l.wings = {{x0, y0, x1, y0 + w}, {x1 - w, y0 + w - kOverlap, x1, y1}};
      break;
    case Footprint::kT:
      l.wings = {{x0, y0, x1, y0 + w}, {-0.5 * w, y0 + w - kOverlap, 0.5 * w, y1}};
      break;
    case Footprint::kU:
      // Main block at the back, wings reaching forward (-y) at both ends.
      l.wings = {{x0, y1 - w, x1, y1}, {x0, y0, x0 + w, y1 - w + kOverlap}, {x1 - w, y0, x1, y1 - w + kOverlap}};
      break;
    case Footprint::kCourtyard:
      l.wings = {{x0, y0, x1, y0 + w},
                 {x0, y1 - w, x1, y1},
                 {x0, y0 + w - kOverlap, x0 + w, y1 - w + kOverlap},
                 {x1 - w, y0 + w - kOverlap, x1, y1 - w + kOverlap}};
      break;
  }
  if (s.annex) {
    const Rect& m = l.wings[0];
    const double cy = 0.5 * (m.y0 + m.y1);
    const double half = 0.5 * std::min(s.annex_width_m, m.length_y() - 0.6);
    l.annex = {m.x1, cy - half, m.x1 + s.annex_length_m, cy + half};
    l.has_annex = true;
  }
  const double corners[4][2] = {{x0, y0}, {x1, y0}, {x1, y1}, {x0, y1}};
  for (const auto& c : corners) {
    if (static_cast<int>(l.towers.size()) >= s.towers) break;
    for (const Rect& r : l.wings) {
      if (r.Contains(c[0], c[1], -1e-6)) {
        l.towers.emplace_back(c[0], c[1], 0.0);
        break;
      }
    }
  }
  return l;
}

double RoofHeight(const BuildingSpec& s, const Rect& r) {
  const double half = 0.5 * std::min(r.length_x(), r.length_y()) + s.roof_overhang_m;
  switch (s.roof) {
    case RoofShape::kGable:
    case RoofShape::kHip: return half * std::tan(s.roof_pitch_rad);
    case RoofShape::kMansard: return 2.2 + (half - 0.9) * std::tan(0.3);
    case RoofShape::kFlat:
    case RoofShape::kDome: return 0.25;
  }
  return 0;
}

void AddRoof(const BuildingSpec& s, const Rect& wing, double z0, TriangleMesh* mesh) {
  const Rect r = wing.Expanded(s.roof_overhang_m);
  switch (s.roof) {
    case RoofShape::kGable:
      AddGable(r, z0, RoofHeight(s, wing), mesh);
      break;
    case RoofShape::kHip:
      AddHip(r, z0, RoofHeight(s, wing), kRoof, mesh);
      break;
    case RoofShape::kMansard: {
      AddFrustum(r, z0, 2.2, 0.9, kRoof, mesh);
      const Rect top = r.Expanded(-0.9);
      const double half = 0.5 * std::min(top.length_x(), top.length_y());
      AddHip(top, z0 + 2.2, half * std::tan(0.3), kRoof, mesh);
      break;
    }
    case RoofShape::kFlat:
    case RoofShape::kDome: {
      const double o = std::min(s.roof_overhang_m, 0.15);
      AddBox({wing.x0 - o, wing.y0 - o, z0}, {wing.x1 + o, wing.y1 + o, z0 + 0.25}, kRoof, mesh);
      // Parapet.
      const double t = 0.2, h = 0.6, zt = z0 + 0.25;
      AddBox({wing.x0 - o, wing.y0 - o, zt}, {wing.x1 + o, wing.y0 - o + t, zt + h}, kTrim, mesh);
      AddBox({wing.x0 - o, wing.y1 + o - t, zt}, {wing.x1 + o, wing.y1 + o, zt + h}, kTrim, mesh);
      AddBox({wing.x0 - o, wing.y0 - o + t, zt}, {wing.x0 - o + t, wing.y1 + o - t, zt + h}, kTrim, mesh);
      AddBox({wing.x1 + o - t, wing.y0 - o + t, zt}, {wing.x1 + o, wing.y1 + o - t, zt + h}, kTrim, mesh);
      break;
    }
  }
}

// True when plan point (x, y) lies inside a wing other than `self`, the
// annex, or near a tower.
bool Hidden(const Layout& l, const BuildingSpec& s, int self, double x, double y, double margin) {
  for (int i = 0; i < static_cast<int>(l.wings.size()); ++i) {
    if (i != self && l.wings[i].Expanded(margin).Contains(x, y, 0)) return true;
  }
  if (l.has_annex && self != -1 && l.annex.Expanded(margin).Contains(x, y, 0)) return true;
  for (const auto& t : l.towers) {
    if (std::hypot(x - t.x(), y - t.y()) < s.tower_radius_m + margin) return true;
  }
  return false;
}

}  // namespace

absl::Status BuildingSpec::Validate() const {
  auto bad = [](absl::string_view what) { return absl::InvalidArgumentError(absl::StrCat("BuildingSpec: ", what)); };
  auto in = [](double v, double lo, double hi) { return std::isfinite(v) && v >= lo && v <= hi; };
  if (!in(length_m, 4, 60) || !in(width_m, 4, 60)) return bad("length_m and width_m must lie in [4, 60]");
  if (footprint != Footprint::kRectangle) {
    const double limit = footprint == Footprint::kCourtyard ? 0.5 * std::min(length_m, width_m) - 1.0
                         : footprint == Footprint::kU       ? std::min(0.5 * length_m - 1.0, width_m - 1.0)
                                                            : std::min(length_m, width_m) - 1.0;
    if (!in(wing_width_m, 3, limit)) {
      return bad(absl::StrCat("wing_width_m must lie in [3, ", limit, "] for this footprint"));
    }
  }
  if (storeys < 1 || storeys > 6) return bad("storeys must lie in [1, 6]");
  if (!in(storey_height_m, 2, 6)) return bad("storey_height_m must lie in [2, 6]");
  if (!in(roof_pitch_rad, 0.1, 1.2)) return bad("roof_pitch_rad must lie in [0.1, 1.2]");
  if (!in(roof_overhang_m, 0, 1.5)) return bad("roof_overhang_m must lie in [0, 1.5]");
  if (!in(dome_radius_m, 0, 20)) return bad("dome_radius_m must lie in [0, 20]");
  if (towers < 0 || towers > 4) return bad("towers must lie in [0, 4]");
  if (!in(tower_radius_m, 0.5, 5)) return bad("tower_radius_m must lie in [0.5, 5]");
  if (tower_extra_storeys < 0 || tower_extra_storeys > 4) return bad("tower_extra_storeys must lie in [0, 4]");
  if (chimneys < 0 || chimneys > 4) return bad("chimneys must lie in [0, 4]");
  if (annex && (!in(annex_length_m, 2, 20) || !in(annex_width_m, 2, 30))) {
    return bad("annex_length_m must lie in [2, 20] and annex_width_m in [2, 30]");
  }
  if (!in(window_width_m, 0.3, 3) || !in(window_height_m, 0.3, storey_height_m - 0.8)) {
    return bad("window_width_m must lie in [0.3, 3] and window_height_m in [0.3, storey_height_m - 0.8]");
  }
  if (!in(window_spacing_m, window_width_m + 0.4, 20)) {
    return bad("window_spacing_m must lie in [window_width_m + 0.4, 20]");
  }
  return absl::OkStatus();
}

absl::StatusOr<TriangleMesh> GenerateBuilding(const BuildingSpec& s) {
  RETURN_IF_ERROR(s.Validate());
  TriangleMesh mesh;
  const Layout l = MakeLayout(s);
  const double H = s.storeys * s.storey_height_m;
  const double sh = s.storey_height_m;
  const Rect& main = l.wings[0];

  // Walls, trim and roofs of every wing.
  for (const Rect& r : l.wings) {
    AddBox({r.x0, r.y0, 0}, {r.x1, r.y1, H}, kWall, &mesh);
    if (s.storey_bands) {
      AddBox({r.x0 - 0.08, r.y0 - 0.08, 0}, {r.x1 + 0.08, r.y1 + 0.08, 0.5}, kTrim, &mesh);
      for (int k = 1; k < s.storeys; ++k) {
        AddBox({r.x0 - 0.06, r.y0 - 0.06, k * sh - 0.1}, {r.x1 + 0.06, r.y1 + 0.06, k * sh + 0.1}, kTrim, &mesh);
      }
      AddBox({r.x0 - 0.12, r.y0 - 0.12, H - 0.3}, {r.x1 + 0.12, r.y1 + 0.12, H}, kTrim, &mesh);
    }
    AddRoof(s, r, H, &mesh);
  }

  // Annex: one storey with a gable whose ridge runs away from the main block.
  if (l.has_annex) {
    const Rect& a = l.annex;
    const double ah = std::min(sh, H);
    AddBox({a.x0 - 0.3, a.y0, 0}, {a.x1, a.y1, ah}, kWall, &mesh);
    const double o = std::min(s.roof_overhang_m, 0.3);
    const Rect roof{a.x0 - 0.3, a.y0 - o, a.x1 + o, a.y1 + o};
    const double h = std::min(0.5 * roof.length_y() * std::tan(s.roof_pitch_rad), H - ah + 0.5 * RoofHeight(s, main));
    if (roof.ridge_along_x()) {
      AddGable(roof, ah, h, &mesh);
    } else {
      AddHip(roof, ah, h, kRoof, &mesh);
    }
    const WallSide side{{a.x1, a.y0, 0}, {0, 1, 0}, {1, 0, 0}, a.length_y()};
    AddWindow(side, 0.5 * a.length_y(), 0.9, s.window_width_m, s.window_height_m, &mesh);
    const WallSide front{{a.x0, a.y0, 0}, {1, 0, 0}, {0, -1, 0}, a.length_x()};
    AddDoor(front, 0.5 * a.length_x(), 0.0, 0.9, std::min(2.1, ah - 0.3), &mesh);
  }

  // Doors, windows and balconies on every visible wall side.
  // The front (door side) faces -y; in a U it faces the courtyard.
  const WallSide main_front = Sides(main)[0];
  const double door_u = 0.5 * main_front.length_m;
  const double door_width = std::max(1.0, s.window_width_m + 0.1);
  if (!Hidden(l, s, 0, main_front.origin.x() + door_u, main_front.origin.y() - 0.3, 0.6)) {
    AddDoor(main_front, door_u, 0.0, door_width, std::min(2.2, sh - 0.4), &mesh);
  }
  for (int wi = 0; wi < static_cast<int>(l.wings.size()); ++wi) {
    const Rect& r = l.wings[wi];
    const auto sides = Sides(r);
    for (int si = 0; si < 4; ++si) {
      const WallSide& w = sides[si];
      const bool is_front = wi == 0 && si == 0;
      const int n = static_cast<int>(std::floor((w.length_m - 0.6) / s.window_spacing_m));
      if (n < 1) continue;
      const double start = 0.5 * (w.length_m - (n - 1) * s.window_spacing_m);
      for (int k = 0; k < n; ++k) {
        const double u = start + k * s.window_spacing_m;
        const Vector3d p = w.origin + w.along * u + w.outward * 0.3;
        if (Hidden(l, s, wi, p.x(), p.y(), 0.6)) continue;
        const bool at_door = is_front && std::abs(u - door_u) < 0.5 * (s.window_width_m + door_width) + 0.3;
        for (int storey = 0; storey < s.storeys; ++storey) {
          const double z0 = storey * sh + 0.9;
          if (at_door && storey == 0) continue;
          if (is_front && s.balconies && storey >= 1 && (k % 2 == (n / 2) % 2)) {
            const double zf = storey * sh;
            const double hw = 0.5 * s.window_width_m + 0.6;
            AddDoor(w, u, zf, s.window_width_m, std::min(2.2, sh - 0.4), &mesh);  // balcony door
            AddWallBox(w, u - hw, u + hw, zf - 0.15, zf, 0.05, 1.0, kTrim, &mesh);
            AddWallBox(w, u - hw, u + hw, zf, zf + 1.0, -0.95, 1.0, kTrim, &mesh);
            AddWallBox(w, u - hw, u - hw + 0.05, zf, zf + 1.0, 0.0, 0.95, kTrim, &mesh);
            AddWallBox(w, u + hw - 0.05, u + hw, zf, zf + 1.0, 0.0, 0.95, kTrim, &mesh);
            continue;
          }
          AddWindow(w, u, z0, s.window_width_m, s.window_height_m, &mesh);
        }
      }
    }
  }

  // Porch in front of the main door.
  if (s.porch) {
    const WallSide& w = main_front;
    const Vector3d c = w.origin + w.along * door_u;
    const Vector3d o = w.outward;
    const double zt = std::min(2.7, sh - 0.2);
    for (double side : {-1.2, 1.2}) {
      const Vector3d post = c + w.along * side + o * 2.0;
      AddBox({post.x() - 0.1, post.y() - 0.1, 0}, {post.x() + 0.1, post.y() + 0.1, zt}, kTrim, &mesh);
    }
    AddWallBox(w, door_u - 1.5, door_u + 1.5, zt, zt + 0.2, 0.05, 2.3, kRoof, &mesh);
    AddWallBox(w, door_u - 1.0, door_u + 1.0, 0.0, 0.18, 0.05, 1.0, kTrim, &mesh);
  }

  // Dormers on the front slope of the main block's gable / hip roof.
  const bool pitched = s.roof == RoofShape::kGable || s.roof == RoofShape::kHip;
  const double main_roof_h = RoofHeight(s, main);
  if (s.dormers && pitched && main.ridge_along_x() && s.footprint != Footprint::kU) {
    const double d = 0.8;  // dormer face behind the wall line
    const double t = std::tan(s.roof_pitch_rad);
    const double z_face = H + (d + s.roof_overhang_m) * t - 0.1;
    const double z_top = z_face + 1.5;
    if (z_top + 0.7 < H + main_roof_h - 0.1) {
      const double yc = 0.5 * (main.y0 + main.y1);
      const int n = static_cast<int>(std::floor((main.length_x() - 2.0) / 3.2));
      const double start = main.x0 + 0.5 * (main.length_x() - (n - 1) * 3.2);
      for (int k = 0; k < n; ++k) {
        const double x = start + k * 3.2;
        if (Hidden(l, s, 0, x, main.y0 + 0.3, 0.8)) continue;
        AddBox({x - 0.75, main.y0 + d, H}, {x + 0.75, yc, z_top}, kWall, &mesh);
        AddGable({x - 0.9, main.y0 + d - 0.15, x + 0.9, yc}, z_top, 0.7, &mesh);
        const WallSide face{{x - 0.75, main.y0 + d, 0}, {1, 0, 0}, {0, -1, 0}, 1.5};
        AddWindow(face, 0.75, z_face + 0.3, 0.8, 0.9, &mesh);
      }
    }
  }

  // Chimneys on the main block, near the ridge ends.
  if (s.chimneys > 0 && s.roof != RoofShape::kFlat && s.roof != RoofShape::kDome) {
    const bool ax = main.ridge_along_x();
    const double a0 = ax ? main.x0 : main.y0, a1 = ax ? main.x1 : main.y1;
    const double bc = ax ? 0.5 * (main.y0 + main.y1) : 0.5 * (main.x0 + main.x1);
    const double ridge_z = H + (s.roof == RoofShape::kMansard ? RoofHeight(s, main) : main_roof_h);
    for (int k = 0; k < s.chimneys; ++k) {
      const double a = (k % 2 == 0) ? a1 - 1.4 - (k / 2) * 2.0 : a0 + 1.4 + (k / 2) * 2.0;
      const double b = bc + ((k / 2) % 2 == 0 ? 0.6 : -0.6);
      const Vector3d c = ax ? Vector3d(a, b, 0) : Vector3d(b, a, 0);
      AddBox({c.x() - 0.35, c.y() - 0.35, H - 0.5}, {c.x() + 0.35, c.y() + 0.35, ridge_z + 0.9}, kWall, &mesh);
      AddBox({c.x() - 0.45, c.y() - 0.45, ridge_z + 0.9}, {c.x() + 0.45, c.y() + 0.45, ridge_z + 1.05}, kTrim,
             &mesh);
    }
  }

  // Central dome on a drum.
  if (s.central_dome || s.roof == RoofShape::kDome) {
    const double cx = 0.5 * (main.x0 + main.x1), cy = 0.5 * (main.y0 + main.y1);
    const double r = s.dome_radius_m > 0 ? s.dome_radius_m : 0.4 * std::min(main.length_x(), main.length_y());
    const double drum_top = H + RoofHeight(s, main) + 0.8;
    AddCylinder(cx, cy, H, drum_top, r, r, kWall, kTrim, &mesh);
    AddCylinder(cx, cy, drum_top - 0.2, drum_top + 0.1, r + 0.15, r + 0.15, kTrim, kTrim, &mesh);
    AddDome(cx, cy, drum_top + 0.1, r, kRoof, &mesh);
    // Lantern with a small cone on the crown.
    const double lr = std::max(0.25, 0.15 * r);
    const double crown = drum_top + 0.1 + r;
    AddCylinder(cx, cy, crown - 0.2, crown + 1.5 * lr, lr, lr, kTrim, kTrim, &mesh);
    AddCylinder(cx, cy, crown + 1.5 * lr, crown + 3.0 * lr, lr * 1.3, 0.0, kRoof, kTrim, &mesh);
  }

  // Towers at the outer corners.
  const double Ht = H + s.tower_extra_storeys * sh;
  for (const Vector3d& t : l.towers) {
    const double r = s.tower_radius_m;
    AddCylinder(t.x(), t.y(), 0, Ht, r, r, kWall, kTrim, &mesh);
    AddCylinder(t.x(), t.y(), Ht - 0.3, Ht, r + 0.12, r + 0.12, kTrim, kTrim, &mesh);
    switch (s.tower_roof) {
      case TowerRoof::kCone:
        AddCylinder(t.x(), t.y(), Ht, Ht + 1.6 * r, r + 0.25, 0.0, kRoof, kTrim, &mesh);
        break;
      case TowerRoof::kDome:
        AddDome(t.x(), t.y(), Ht, r + 0.05, kRoof, &mesh);
        break;
      case TowerRoof::kFlat:
        AddCylinder(t.x(), t.y(), Ht, Ht + 0.5, r + 0.12, r + 0.12, kTrim, kTrim, &mesh);
        break;
    }
    // Tower windows, facing away from the building's centre.
    const Vector3d out = Vector3d(t.x(), t.y(), 0).normalized();
    const Vector3d along(-out.y(), out.x(), 0);
    for (int storey = 0; storey < s.storeys + s.tower_extra_storeys; ++storey) {
      const double z0 = storey * sh + 0.9;
      const Vector3d c = t + out * r;
      // A slim window as a box oriented with the axes nearest to `out`.
      const bool x_facing = std::abs(out.x()) > std::abs(out.y());
      const double hw = 0.3;
      if (x_facing) {
        const double sx = out.x() > 0 ? 1 : -1;
        const double xs = t.x() + sx * r;
        AddBox({std::min(xs - sx * 0.3, xs + sx * 0.08), c.y() - hw, z0},
               {std::max(xs - sx * 0.3, xs + sx * 0.08), c.y() + hw, z0 + std::min(1.4, s.window_height_m)}, kWindow,
               &mesh);
      } else {
        const double sy = out.y() > 0 ? 1 : -1;
        const double ys = t.y() + sy * r;
        AddBox({c.x() - hw, std::min(ys - sy * 0.3, ys + sy * 0.08), z0},
               {c.x() + hw, std::max(ys - sy * 0.3, ys + sy * 0.08), z0 + std::min(1.4, s.window_height_m)}, kWindow,
               &mesh);
      }
      (void)along;
    }
  }

  // Centre on x = y = 0 (the ground stays at z = 0).
  const Bounds3d b = mesh.Bounds();
  const Vector3d shift(-b.center().x(), -b.center().y(), 0);
  for (auto& v : mesh.vertices_m) v += shift;
  return mesh;
}

namespace {

// Uniform in [0, 1) from the top 53 bits: the same on every platform.
double Uniform01(std::mt19937_64& rng) { return static_cast<double>(rng() >> 11) * 0x1.0p-53; }
double Uniform(std::mt19937_64& rng, double lo, double hi) { return lo + (hi - lo) * Uniform01(rng); }
int UniformInt(std::mt19937_64& rng, int lo, int hi) {  // inclusive
  const int v = lo + static_cast<int>(Uniform01(rng) * (hi - lo + 1));
  return std::min(v, hi);
}
bool Chance(std::mt19937_64& rng, double p) { return Uniform01(rng) < p; }

}  // namespace

BuildingSpec RandomBuildingSpec(uint64_t seed) {
  std::mt19937_64 rng(seed);
  BuildingSpec s;
  const double f = Uniform01(rng);
  s.footprint = f < 0.35   ? Footprint::kRectangle
                : f < 0.55 ? Footprint::kL
                : f < 0.70 ? Footprint::kT
                : f < 0.85 ? Footprint::kU
                           : Footprint::kCourtyard;
  const bool wide = s.footprint == Footprint::kU || s.footprint == Footprint::kCourtyard;
  s.length_m = Uniform(rng, wide ? 14.0 : 6.0, 34.0);
  s.width_m = Uniform(rng, wide ? 14.0 : 6.0, std::max(wide ? 14.0 : 6.0, std::min(s.length_m, 26.0)));
  const double min_side = std::min(s.length_m, s.width_m);
  const double wing_max = wide ? 0.5 * min_side - 1.0 : min_side - 1.0;
  s.wing_width_m = Uniform(rng, 3.5, std::max(3.5, std::min(wing_max, 9.0)));
  s.storeys = UniformInt(rng, 1, 4);
  s.storey_height_m = Uniform(rng, 2.8, 3.4);
  const double r = Uniform01(rng);
  s.roof = r < 0.2    ? RoofShape::kFlat
           : r < 0.5  ? RoofShape::kGable
           : r < 0.75 ? RoofShape::kHip
           : r < 0.9  ? RoofShape::kMansard
                      : RoofShape::kDome;
  s.roof_pitch_rad = Uniform(rng, 0.35, 0.8);
  s.roof_overhang_m = Uniform(rng, 0.1, 0.5);
  s.central_dome = s.roof == RoofShape::kHip && Chance(rng, 0.1);
  s.towers = Chance(rng, 0.25) ? UniformInt(rng, 1, 4) : 0;
  s.tower_radius_m = Uniform(rng, 1.0, 2.0);
  s.tower_extra_storeys = UniformInt(rng, 0, 2);
  s.tower_roof = static_cast<TowerRoof>(UniformInt(rng, 0, 2));
  const bool pitched = s.roof == RoofShape::kGable || s.roof == RoofShape::kHip || s.roof == RoofShape::kMansard;
  s.chimneys = pitched && Chance(rng, 0.6) ? UniformInt(rng, 1, 2) : 0;
  s.porch = Chance(rng, 0.4);
  s.dormers = pitched && Chance(rng, 0.3);
  s.balconies = s.storeys >= 2 && Chance(rng, 0.3);
  s.storey_bands = Chance(rng, 0.5);
  s.annex = (s.footprint == Footprint::kRectangle || s.footprint == Footprint::kL) && Chance(rng, 0.3);
  s.annex_length_m = Uniform(rng, 3.0, 6.0);
  s.annex_width_m = Uniform(rng, 3.0, 7.0);
  s.window_width_m = Uniform(rng, 0.7, 1.5);
  s.window_height_m = Uniform(rng, 1.0, std::min(1.8, s.storey_height_m - 1.0));
  s.window_spacing_m = Uniform(rng, s.window_width_m + 1.0, s.window_width_m + 2.5);
  return s;
}

std::vector<std::string> BuiltInSceneNames() { return {"box_house", "palace", "village_house"}; }

absl::StatusOr<BuildingSpec> BuiltInBuildingSpec(const std::string& name) {
  BuildingSpec s;
  if (name == "box_house") {
    s.footprint = Footprint::kRectangle;
    s.length_m = 6.0;
    s.width_m = 5.0;
    s.storeys = 1;
    s.storey_height_m = 4.1;
    s.roof = RoofShape::kFlat;
    s.roof_overhang_m = 0.0;
    s.window_height_m = 1.5;
    s.window_spacing_m = 2.4;
    return s;
  }
  if (name == "palace") {
    s.footprint = Footprint::kU;
    s.length_m = 21.8;
    s.width_m = 11.8;
    s.wing_width_m = 5.6;
    s.storeys = 3;
    s.storey_height_m = 3.0;
    s.roof = RoofShape::kHip;
    s.roof_pitch_rad = 0.5;
    s.roof_overhang_m = 0.35;
    s.central_dome = true;
    s.dome_radius_m = 2.1;
    s.towers = 4;
    s.tower_radius_m = 1.4;
    s.tower_extra_storeys = 1;
    s.tower_roof = TowerRoof::kCone;
    s.storey_bands = true;
    s.balconies = true;
    s.porch = true;
    s.window_width_m = 1.0;
    s.window_height_m = 1.6;
    s.window_spacing_m = 2.2;
    return s;
  }
  if (name == "village_house") {
    s.footprint = Footprint::kRectangle;
    s.length_m = 9.5;
    s.width_m = 8.0;
    s.storeys = 2;
    s.storey_height_m = 3.0;
    s.roof = RoofShape::kGable;
    s.roof_pitch_rad = 0.85;
    s.roof_overhang_m = 0.4;
    s.chimneys = 1;
    s.porch = true;
    s.dormers = true;
    s.annex = true;
    s.annex_length_m = 4.0;
    s.annex_width_m = 5.0;
    s.window_width_m = 1.0;
    s.window_height_m = 1.3;
    s.window_spacing_m = 2.4;
    return s;
  }
  return absl::NotFoundError(
      absl::StrCat("unknown built-in scene '", name, "' (known: ", absl::StrJoin(BuiltInSceneNames(), ", "), ")"));
}

absl::StatusOr<Scene> BuiltInScene(const std::string& name) {
  ASSIGN_OR_RETURN(const BuildingSpec spec, BuiltInBuildingSpec(name));
  ASSIGN_OR_RETURN(TriangleMesh mesh, GenerateBuilding(spec));
  return MakeScene(name, std::move(mesh));
}

absl::StatusOr<Scene> RandomScene(uint64_t seed) {
  ASSIGN_OR_RETURN(TriangleMesh mesh, GenerateBuilding(RandomBuildingSpec(seed)));
  return MakeScene(absl::StrCat("random_", seed), std::move(mesh));
}

absl::StatusOr<Scene> LoadNamedScene(const std::string& name, int64_t seed, bool place_on_ground) {
  if (seed >= 0) return RandomScene(static_cast<uint64_t>(seed));
  if (absl::StartsWith(name, "seed:")) {
    uint64_t n = 0;
    if (!absl::SimpleAtoi(name.substr(5), &n)) {
      return absl::InvalidArgumentError(absl::StrCat("scene ", name, ": seed:N needs a non-negative integer N"));
    }
    return RandomScene(n);
  }
  if (absl::EndsWithIgnoreCase(name, ".obj") || absl::EndsWithIgnoreCase(name, ".ply")) {
    SceneOptions options;
    options.place_on_ground = place_on_ground;
    return LoadSceneFromFile(name, options);
  }
  return BuiltInScene(name);
}

}  // namespace predrecon::sim
