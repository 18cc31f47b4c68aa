// Image files: the dataset's PNGs. OpenCV stays in the .cc; a library of its
// own (predrecon_image_io) so that only what writes images links it.
#pragma once

#include <string>

#include "absl/status/status.h"
#include "core/image.h"

namespace predrecon {

// Writes an RGB image as PNG, atomically (WriteFileAtomically). Errors:
// kInvalidArgument for an empty or inconsistent image, kUnavailable when the
// file cannot be written (the message names the path and the system's reason,
// e.g. "No space left on device").
absl::Status WritePng(const std::string& path, const ColorImage& image);

}  // namespace predrecon
