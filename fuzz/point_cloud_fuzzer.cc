// Fuzz target "point_cloud": the point-cloud file reader
// (core/point_cloud_io.h, ReadPointCloud through PCL's PLY and PCD readers).
// The first input byte picks the format (even: .ply, odd: .pcd); the rest is
// the file. The reader takes a path, so it is written to a scratch file first.
// PCL itself is not instrumented (Debian's build), so a bug inside it shows
// as a crash or a timeout, not as a sanitizer report.
#include "core/point_cloud_io.h"
#include "fuzz/fuzz_support.h"

// PCL's console (pcl/console/print.h, declared here so that the harness needs
// no PCL include path): its readers print a line per odd header, which would
// fill the fuzz log.
namespace pcl::console {
enum VERBOSITY_LEVEL { L_ALWAYS, L_ERROR, L_WARN, L_INFO, L_DEBUG, L_VERBOSE };
void setVerbosityLevel(VERBOSITY_LEVEL level);
}  // namespace pcl::console

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  pcl::console::setVerbosityLevel(pcl::console::L_ALWAYS);
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  const std::string path =
      predrecon::fuzz::WriteScratch((data[0] & 1) != 0 ? "cloud.pcd" : "cloud.ply", data + 1, size - 1);
  (void)predrecon::ReadPointCloud(path);
  return 0;
}
