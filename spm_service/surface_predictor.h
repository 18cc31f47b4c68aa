// The interface the SurfacePrediction service calls: from a partial surface,
// predict the complete one (Section IV of the paper). The network, its
// inference engine and dynamic batching implement it (issue 4); until then
// the service runs with UnavailableSurfacePredictor and says so.
//
// Frames and units: world frame, metres. Implementations must be thread-safe:
// the service calls Predict from many threads at once.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <string>

#include "absl/status/statusor.h"
#include "core/geometry.h"
#include "core/stop_condition.h"

namespace predrecon::spm {

struct PredictionInput {
  std::string drone_id;
  PointCloud3f partial_surface;  // world frame, metres; validated, non-empty
  std::optional<Pose4> pose;     // where the drone was, if known
};

struct Prediction {
  PointCloud3f predicted_surface;                      // M_P, world frame
  uint32_t input_points = 0;                           // N_C fed to the network
  uint32_t predicted_points = 0;                       // fine prediction size
  Eigen::Vector3d extent_m = Eigen::Vector3d::Zero();  // per-axis scale estimate
  double scale_m = 0.0;                                // s_t, Eq. (2)
  Eigen::Vector3d centroid_m = Eigen::Vector3d::Zero();
  double queue_ms = 0.0;
  double preprocess_ms = 0.0;
  double inference_ms = 0.0;
  uint32_t batch_size = 1;
};

struct ModelDescription {
  std::string model_id;
  std::string model_version;
  std::string architecture;
  uint64_t parameters = 0;
  uint32_t input_points = 0;
  uint32_t output_points = 0;
  std::string device;
  uint32_t threads = 0;
  uint32_t max_batch_size = 1;
  double batch_window_ms = 0.0;
};

class SurfacePredictor {
 public:
  virtual ~SurfacePredictor() = default;
  // Errors: DEADLINE_EXCEEDED / CANCELLED through `stop`; UNAVAILABLE while
  // loading; INTERNAL for a failure inside the model.
  virtual absl::StatusOr<Prediction> Predict(const PredictionInput& input, const StopCondition& stop) = 0;
  virtual absl::StatusOr<ModelDescription> Describe() const = 0;
};

// A predictor that answers every call with UNIMPLEMENTED and `reason`.
std::unique_ptr<SurfacePredictor> MakeUnavailableSurfacePredictor(std::string reason);

}  // namespace predrecon::spm
