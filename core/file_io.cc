#include "core/file_io.h"

#include <cerrno>
#include <cstdio>
#include <cstring>

#include "absl/strings/str_cat.h"

namespace predrecon {

absl::Status WriteFileAtomically(const std::string& path, const void* data, std::size_t size) {
  // A hidden temporary beside the file, renamed over it once complete.
  const std::size_t slash = path.rfind('/');
  const std::string tmp = slash == std::string::npos ? "." + path
                                                     : path.substr(0, slash + 1) + "." + path.substr(slash + 1);
  std::FILE* f = std::fopen(tmp.c_str(), "wb");
  if (f == nullptr) return absl::UnavailableError(absl::StrCat(path, ": cannot write: ", std::strerror(errno)));
  const bool written = std::fwrite(data, 1, size, f) == size && std::fflush(f) == 0;
  const int write_errno = errno;
  const bool closed = std::fclose(f) == 0;
  const int close_errno = errno;
  if (!written || !closed) {
    std::remove(tmp.c_str());
    return absl::UnavailableError(
        absl::StrCat(path, ": cannot write: ", std::strerror(!written ? write_errno : close_errno)));
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    const int rename_errno = errno;
    std::remove(tmp.c_str());
    return absl::UnavailableError(absl::StrCat(path, ": cannot write: ", std::strerror(rename_errno)));
  }
  return absl::OkStatus();
}

}  // namespace predrecon
