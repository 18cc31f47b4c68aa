#include "core/image_io.h"

#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "absl/strings/str_cat.h"
#include "core/file_io.h"

namespace predrecon {

absl::Status WritePng(const std::string& path, const ColorImage& image) {
  if (image.width_px <= 0 || image.height_px <= 0 ||
      image.rgb.size() != static_cast<std::size_t>(image.width_px) * image.height_px * 3) {
    return absl::InvalidArgumentError(absl::StrCat(path, ": not written: the image is empty or its size (",
                                                   image.rgb.size(), " bytes) does not match ", image.width_px,
                                                   " x ", image.height_px, " x 3"));
  }
  std::vector<uchar> png;
  try {
    const cv::Mat rgb(image.height_px, image.width_px, CV_8UC3, const_cast<uint8_t*>(image.rgb.data()));
    cv::Mat bgr;
    cv::cvtColor(rgb, bgr, cv::COLOR_RGB2BGR);
    if (!cv::imencode(".png", bgr, png)) return absl::InternalError(absl::StrCat(path, ": cannot encode the PNG"));
  } catch (const cv::Exception& e) {
    return absl::InternalError(absl::StrCat(path, ": cannot encode the PNG: ", e.what()));
  }
  return WriteFileAtomically(path, png.data(), png.size());
}

}  // namespace predrecon
