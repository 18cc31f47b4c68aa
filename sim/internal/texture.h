// Procedural surface textures for the colour camera (private to sim/).
// Patterns live in world coordinates on the surface, so every view of a
// point sees the same colour (what stereo matching and SIFT need).
#pragma once

#include <cstdint>

#include <Eigen/Core>

namespace predrecon::sim::internal {

// Value noise in [0, 1] on the integer lattice, smoothly interpolated.
float ValueNoise2(float x, float y, uint32_t seed);

// Sum of `octaves` ValueNoise2 octaves from wavelength `wavelength_m`
// halving each time, skipping octaves finer than twice `footprint_m` (the
// surface size of a pixel, against aliasing); in about [0, 1].
float Fbm2(float u, float v, float wavelength_m, int octaves, float footprint_m, uint32_t seed);

// Albedo (linear RGB in [0, 1]) of material `material` at world point p_W
// with unit face normal n_W seen by a pixel covering `footprint_m`.
Eigen::Vector3f Albedo(uint16_t material, const Eigen::Vector3f& p_W, const Eigen::Vector3f& n_W, float footprint_m);

// Sky colour seen in unit direction d_W.
Eigen::Vector3f SkyColor(const Eigen::Vector3f& d_W);

}  // namespace predrecon::sim::internal
