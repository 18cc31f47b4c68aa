#include "planner_service/ghpr.h"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "absl/strings/str_cat.h"

// After every C++ header: qhull defines macros (True, False, ...).
#include <libqhull_r/qhull_ra.h>

namespace predrecon::planner {
namespace {

// qhull's error output, kept in memory so that it can go into a Status.
class ErrorStream {
 public:
  ErrorStream() : file_(open_memstream(&buffer_, &size_)) {}
  ~ErrorStream() {
    if (file_ != nullptr) std::fclose(file_);
    std::free(buffer_);
  }
  ErrorStream(const ErrorStream&) = delete;
  ErrorStream& operator=(const ErrorStream&) = delete;
  FILE* file() { return file_ != nullptr ? file_ : stderr; }
  std::string Text() {
    if (file_ == nullptr) return "";
    std::fflush(file_);
    std::string text(buffer_ != nullptr ? buffer_ : "", size_);
    // The first lines name the error; the rest is qhull's option dump.
    std::size_t cut = 0;
    for (int lines = 0; lines < 3 && cut != std::string::npos; ++lines) cut = text.find('\n', cut + 1);
    return cut == std::string::npos ? text : text.substr(0, cut);
  }

 private:
  char* buffer_ = nullptr;
  std::size_t size_ = 0;
  FILE* file_;
};

}  // namespace

absl::Status GhprOptions::Validate() const {
  if (!(gamma > 0.0 && gamma <= 1.0)) return absl::InvalidArgumentError("gamma: must be in (0, 1]");
  return absl::OkStatus();
}

absl::StatusOr<GhprResult> Ghpr(const std::vector<Eigen::Vector3f>& points_W, const Eigen::Vector3d& viewpoint_W,
                                const GhprOptions& options) {
  if (absl::Status s = options.Validate(); !s.ok()) return s;
  const int n = static_cast<int>(points_W.size());
  GhprResult result;
  result.visible.assign(n, 0);

  // Relative to the viewpoint, and the largest distance (the kernel's scale).
  std::vector<double> norms(n);
  double d_max = 0.0;
  int usable = 0;
  for (int i = 0; i < n; ++i) {
    norms[i] = (points_W[i].cast<double>() - viewpoint_W).norm();
    d_max = std::max(d_max, norms[i]);
    usable += norms[i] > 1e-3;
  }
  if (usable < 4) return absl::InvalidArgumentError(absl::StrCat("GHPR needs 4 points away from the viewpoint, got ", usable));

  // The exponential inversion; the viewpoint is the origin (the last point).
  // Points at the viewpoint go to the origin too: never a hull vertex of
  // their own.
  std::vector<coordT> coords(3 * (n + 1), 0.0);
  for (int i = 0; i < n; ++i) {
    if (norms[i] <= 1e-3) continue;
    const Eigen::Vector3d dir = (points_W[i].cast<double>() - viewpoint_W) / norms[i];
    const double r = std::pow(norms[i] / d_max, -options.gamma);
    for (int a = 0; a < 3; ++a) coords[3 * i + a] = dir[a] * r;
  }

  ErrorStream errors;
  qhT qh_storage;
  qhT* qh = &qh_storage;
  qh_zero(qh, errors.file());
  // Triangulated output; no pre-merging and none of the bookkeeping we do
  // not read (Q3 Q5 Q8) is the fast path; should that hit a precision
  // problem, the default merging handles it.
  char fast_flags[] = "qhull Q0 Qt Q3 Q5 Q8";
  int exit_code = qh_new_qhull(qh, 3, n + 1, coords.data(), False, fast_flags, nullptr, errors.file());
  if (exit_code != 0) {
    qh_freeqhull(qh, !qh_ALL);
    int current_long = 0, total_long = 0;
    qh_memfreeshort(qh, &current_long, &total_long);
    qh_zero(qh, errors.file());
    char flags[] = "qhull Qt";
    exit_code = qh_new_qhull(qh, 3, n + 1, coords.data(), False, flags, nullptr, errors.file());
  }
  absl::Status status = absl::OkStatus();
  if (exit_code != 0) {
    status = absl::InternalError(absl::StrCat("qhull failed (", exit_code, "): ", errors.Text()));
  } else {
    vertexT* vertex;
    FORALLvertices {
      const int id = qh_pointid(qh, vertex->point);
      if (id >= 0 && id < n && norms[id] > 1e-3 && !result.visible[id]) {
        result.visible[id] = 1;
        ++result.visible_count;
      }
    }
    facetT* facet;
    vertexT** vertexp;
    FORALLfacets {
      std::array<int32_t, 3> tri;
      int k = 0;
      bool keep = true;
      FOREACHvertex_(facet->vertices) {
        const int id = qh_pointid(qh, vertex->point);
        if (id < 0 || id >= n || k == 3) {
          keep = false;
          break;
        }
        tri[k++] = id;
      }
      if (keep && k == 3) result.triangles.push_back(tri);
    }
  }
  qh_freeqhull(qh, !qh_ALL);
  int current_long = 0, total_long = 0;
  qh_memfreeshort(qh, &current_long, &total_long);
  if (!status.ok()) return status;
  return result;
}

}  // namespace predrecon::planner
