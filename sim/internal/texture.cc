// Procedural textures: value noise, brick, roof tiles, glazing, wood, stone,
// grass.
#include "sim/internal/texture.h"

#include <algorithm>
#include <cmath>

#include "sim/mesh.h"

namespace predrecon::sim::internal {
namespace {

using Eigen::Vector3f;

inline uint32_t Hash(int32_t x, int32_t y, uint32_t seed) {
  uint32_t h = static_cast<uint32_t>(x) * 0x8DA6B343u ^ static_cast<uint32_t>(y) * 0xD8163841u ^ seed * 0xCB1AB31Fu;
  h ^= h >> 15;
  h *= 0x2C1B3C6Du;
  h ^= h >> 12;
  return h;
}

inline float Hash01(int32_t x, int32_t y, uint32_t seed) {
  return static_cast<float>(Hash(x, y, seed) >> 8) * (1.0f / 16777216.0f);
}

// floor() without a libm call (the build does not assume SSE4.1).
inline float FastFloor(float x) {
  const float t = static_cast<float>(static_cast<int32_t>(x));
  return t > x ? t - 1.0f : t;
}

inline float Smooth(float t) { return t * t * (3.0f - 2.0f * t); }
inline float Clamp01(float x) { return std::min(1.0f, std::max(0.0f, x)); }
inline float Fract(float x) { return x - FastFloor(x); }

// Value noise in [0, 1]: bilinear, smoothstep-weighted lattice values.
inline float Noise(float x, float y, uint32_t seed) {
  const float fx = FastFloor(x), fy = FastFloor(y);
  const int32_t ix = static_cast<int32_t>(fx), iy = static_cast<int32_t>(fy);
  const float tx = Smooth(x - fx), ty = Smooth(y - fy);
  const float a = Hash01(ix, iy, seed), b = Hash01(ix + 1, iy, seed);
  const float c = Hash01(ix, iy + 1, seed), d = Hash01(ix + 1, iy + 1, seed);
  const float ab = a + (b - a) * tx, cd = c + (d - c) * tx;
  return ab + (cd - ab) * ty;
}

// How much of a pattern with feature size `feature_m` survives at this
// footprint: 1 when well resolved, 0 when far below a pixel.
inline float Detail(float feature_m, float footprint_m) { return Clamp01(1.5f - footprint_m / feature_m); }

Vector3f Lerp(const Vector3f& a, const Vector3f& b, float t) { return a + (b - a) * t; }

Vector3f Brick(float u, float v, float fp) {
  constexpr float kW = 0.24f, kH = 0.075f, kMortar = 0.012f;
  const float row = FastFloor(v / kH);
  const float us = u / kW + 0.5f * (static_cast<int>(row) & 1);
  const float col = FastFloor(us);
  const float fu = (us - col) * kW, fv = (v / kH - row) * kH;
  const float tone = Hash01(static_cast<int32_t>(col), static_cast<int32_t>(row), 11u);
  const float grain = Fbm2(u, v, 0.6f, 4, fp, 12u);
  Vector3f brick = Vector3f(0.60f, 0.32f, 0.22f) * (0.72f + 0.5f * tone) * (0.8f + 0.4f * grain);
  const Vector3f mortar = Vector3f(0.74f, 0.71f, 0.64f) * (0.85f + 0.3f * grain);
  const bool in_mortar = fu < kMortar || fv < kMortar;
  const Vector3f pattern = in_mortar ? mortar : brick;
  const Vector3f average = Lerp(Vector3f(0.60f, 0.32f, 0.22f) * (0.97f) * (0.8f + 0.4f * grain), mortar, 0.2f);
  return Lerp(average, pattern, Detail(kMortar * 2.0f, fp));
}

Vector3f RoofTiles(float u, float v, float fp) {
  constexpr float kRow = 0.22f, kTile = 0.2f;
  const float row = FastFloor(v / kRow);
  const float us = u / kTile + 0.5f * (static_cast<int>(row) & 1);
  const float col = FastFloor(us);
  const float fv = v / kRow - row, fu = us - col;
  const float tone = Hash01(static_cast<int32_t>(col), static_cast<int32_t>(row), 21u);
  const float grain = Fbm2(u, v, 1.5f, 6, fp, 22u);
  const Vector3f base = Vector3f(0.56f, 0.22f, 0.13f) * (0.8f + 0.4f * grain);
  // Each tile darkens towards its lower edge and at its side seams.
  const float shade = (0.6f + 0.4f * fv) * (fu < 0.06f ? 0.7f : 1.0f) * (0.8f + 0.35f * tone);
  return Lerp(base * 0.82f, base * shade, Detail(0.05f, fp));
}

Vector3f FlatRoof(float u, float v, float fp) {
  const float g = Fbm2(u, v, 2.0f, 7, fp, 31u);
  const float speck = Hash01(static_cast<int32_t>(FastFloor(u / 0.03f)), static_cast<int32_t>(FastFloor(v / 0.03f)), 32u);
  return Vector3f(0.42f, 0.41f, 0.40f) * (0.7f + 0.5f * g + 0.2f * Detail(0.03f, fp) * (speck - 0.5f));
}

Vector3f Glass(float u, float v, float fp) {
  const float fu = Fract(u / 0.5f), fv = Fract(v / 0.45f);
  const float g = Fbm2(u, v, 0.8f, 4, fp, 41u);
  const Vector3f glass = Vector3f(0.10f, 0.15f, 0.22f) + Vector3f(0.25f, 0.28f, 0.30f) * g;
  const bool frame = fu < 0.08f || fv < 0.09f;
  return Lerp(glass * 1.2f, frame ? Vector3f(0.88f, 0.87f, 0.84f) : glass, Detail(0.04f, fp));
}

Vector3f Wood(float u, float v, float fp) {
  const float plank = FastFloor(u / 0.12f);
  const float fu = Fract(u / 0.12f);
  const float streak = Fbm2(u * 12.0f + plank * 7.0f, v * 0.8f, 1.0f, 5, fp * 12.0f, 51u);
  const float tone = Hash01(static_cast<int32_t>(plank), 0, 52u);
  Vector3f wood = Vector3f(0.42f, 0.25f, 0.12f) * (0.7f + 0.35f * streak + 0.2f * tone);
  if (fu < 0.06f) wood *= 1.0f - 0.5f * Detail(0.01f, fp);
  return wood;
}

Vector3f Stone(float u, float v, float fp) {
  const float g = Fbm2(u, v, 1.2f, 6, fp, 61u);
  // Ashlar joints every 0.6 x 0.3 m.
  const float row = FastFloor(v / 0.3f);
  const float us = u / 0.6f + 0.5f * (static_cast<int>(row) & 1);
  const bool joint = Fract(us) < 0.02f || Fract(v / 0.3f) < 0.04f;
  const Vector3f stone = Vector3f(0.80f, 0.77f, 0.70f) * (0.78f + 0.35f * g);
  return joint ? Lerp(stone, stone * 0.6f, Detail(0.01f, fp)) : stone;
}

Vector3f Grass(float u, float v, float fp) {
  const float patches = Fbm2(u, v, 8.0f, 2, fp, 71u);
  const float fine = Fbm2(u, v, 0.5f, 6, fp, 72u);
  const Vector3f grass = Vector3f(0.26f, 0.42f, 0.15f) * (0.7f + 0.6f * fine);
  const Vector3f dirt = Vector3f(0.46f, 0.39f, 0.28f) * (0.7f + 0.6f * fine);
  return Lerp(grass, dirt, Clamp01((patches - 0.45f) * 3.0f));
}

Vector3f Generic(uint16_t material, float u, float v, float fp) {
  const uint32_t h = Hash(material, 0, 81u);
  const Vector3f base(0.35f + 0.5f * ((h & 0xff) / 255.0f), 0.35f + 0.5f * (((h >> 8) & 0xff) / 255.0f),
                      0.35f + 0.5f * (((h >> 16) & 0xff) / 255.0f));
  return base * (0.6f + 0.6f * Fbm2(u, v, 1.0f, 7, fp, 82u));
}

}  // namespace

float ValueNoise2(float x, float y, uint32_t seed) { return Noise(x, y, seed); }

float Fbm2(float u, float v, float wavelength_m, int octaves, float footprint_m, uint32_t seed) {
  float sum = 0.0f, norm = 0.0f, amp = 1.0f, freq = 1.0f / wavelength_m;
  for (int k = 0; k < octaves; ++k) {
    const float w = Detail(0.5f / freq, footprint_m);
    // A skipped (unresolved) octave contributes its mean.
    if (w <= 0.0f) {  // this and all finer octaves are unresolved: they add their mean
      float rest = 0.0f;
      for (int j = k; j < octaves; ++j, amp *= 0.55f) rest += amp;
      sum += 0.5f * rest;
      norm += rest;
      break;
    }
    sum += amp * (w * Noise(u * freq, v * freq, seed + 101u * k) + (1.0f - w) * 0.5f);
    norm += amp;
    amp *= 0.55f;
    freq *= 2.0f;
  }
  return sum / norm;
}

Eigen::Vector3f Albedo(uint16_t material, const Vector3f& p, const Vector3f& n, float fp) {
  // Surface coordinates: u horizontal along the face, v up the face (z on
  // walls, up the slope on roofs); x, y on near-horizontal faces.
  float u, v;
  const bool horizontal = std::abs(n.z()) > 0.9f;
  if (horizontal) {
    u = p.x();
    v = p.y();
  } else {
    const Vector3f t = Vector3f(-n.y(), n.x(), 0.0f).normalized();
    Vector3f b = n.cross(t);
    if (b.z() < 0) b = -b;
    u = p.dot(t);
    v = p.dot(b);
  }
  switch (material) {
    case MaterialId(Material::kWall): return Brick(u, v, fp);
    case MaterialId(Material::kRoof): return horizontal ? FlatRoof(u, v, fp) : RoofTiles(u, v, fp);
    case MaterialId(Material::kWindow): return horizontal ? Stone(u, v, fp) : Glass(u, v, fp);
    case MaterialId(Material::kDoor): return horizontal ? Stone(u, v, fp) : Wood(u, v, fp);
    case MaterialId(Material::kTrim): return Stone(u, v, fp);
    case MaterialId(Material::kGround): return Grass(u, v, fp);
    default: return Generic(material, u, v, fp);
  }
}

Eigen::Vector3f SkyColor(const Vector3f& d) {
  const float t = Clamp01(d.z());
  return Lerp(Vector3f(0.78f, 0.84f, 0.90f), Vector3f(0.36f, 0.56f, 0.86f), std::sqrt(t));
}

}  // namespace predrecon::sim::internal
