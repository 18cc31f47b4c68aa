// Fuzz target "colmap": the COLMAP text model reader (client/colmap.h,
// ReadColmapText: cameras.txt and images.txt). The input is the two files one
// after the other, split at the first line "%%images.txt" (no such line: all
// of it is cameras.txt and images.txt is empty). The reader takes a folder,
// so the files are written to a scratch folder first.
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>

#include "client/colmap.h"
#include "fuzz/fuzz_support.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string input(reinterpret_cast<const char*>(data), size);
  const std::string marker = "%%images.txt\n";
  const std::size_t split = input.find(marker);
  const std::string cameras = split == std::string::npos ? input : input.substr(0, split);
  const std::string images = split == std::string::npos ? "" : input.substr(split + marker.size());
  static const std::string folder = [] {
    const std::string f = predrecon::fuzz::ScratchDir() + "/colmap";
    std::filesystem::create_directories(f);
    return f;
  }();
  predrecon::fuzz::WriteScratch("colmap/cameras.txt", cameras.data(), cameras.size());
  predrecon::fuzz::WriteScratch("colmap/images.txt", images.data(), images.size());
  (void)predrecon::client::ReadColmapText(folder);
  return 0;
}
