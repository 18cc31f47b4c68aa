// An 8-bit RGB image, as a capture camera delivers it (the simulator's
// renderer, a real camera's driver) and the dataset writes it.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

namespace predrecon {

// Row-major, 3 bytes per pixel (R, G, B).
struct ColorImage {
  int width_px = 0;
  int height_px = 0;
  std::vector<uint8_t> rgb;

  const uint8_t* at(int col, int row) const { return &rgb[(static_cast<std::size_t>(row) * width_px + col) * 3]; }
};

}  // namespace predrecon
