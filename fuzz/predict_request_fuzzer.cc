// Fuzz target "predict_request": SurfacePrediction.Predict end to end. The
// input is a serialized PredictRequest; the service's own path,
// PredictFromRequest, validates it, converts it and runs the inference engine
// over the shipped weights (models/spm.weights): resampling to N_C, the
// centroid transform and scale estimation, the network's forward pass on the
// CPU and the inverse normalisation. N_C is cut to PREDRECON_FUZZ_SPM_POINTS
// (default 256; the network is resolution-agnostic) and the fine prediction
// to PREDRECON_FUZZ_SPM_FINE_POINTS (default 512, the shipped network's
// coarse count), so that one forward pass costs milliseconds, not the
// ~200 ms of N_C = 8192. The weights are found at PREDRECON_SPM_WEIGHTS or
// models/spm.weights in the source tree; without them the target still
// fuzzes validation and conversion (with a predictor that answers
// UNIMPLEMENTED) and says so once.
//
// Built with PREDRECON_FUZZ_VALIDATION_ONLY it is the target
// "predict_validation": that predictor always, at thousands of inputs a second.
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <string>

#include "absl/time/time.h"
#include "fuzz/fuzz_support.h"
#include "spm_service/inference_engine.h"
#include "spm_service/spm_grpc_service.h"

namespace {

predrecon::spm::SurfacePredictor& ThePredictor() {
  static predrecon::spm::SurfacePredictor* predictor = []() -> predrecon::spm::SurfacePredictor* {
#ifdef PREDRECON_FUZZ_VALIDATION_ONLY
    return predrecon::spm::MakeUnavailableSurfacePredictor("validation only").release();
#endif
    predrecon::spm::InferenceEngineOptions options;
    const char* w = std::getenv("PREDRECON_SPM_WEIGHTS");
    options.weights_path = w != nullptr ? w : PREDRECON_SOURCE_DIR "/models/spm.weights";
    const char* n = std::getenv("PREDRECON_FUZZ_SPM_POINTS");
    options.input_points = n != nullptr ? std::atoi(n) : 256;
    // The smallest fine prediction: one coarse set (512 points in the shipped weights).
    const char* f = std::getenv("PREDRECON_FUZZ_SPM_FINE_POINTS");
    options.fine_points = f != nullptr ? std::atoi(f) : 512;
    options.device = "cpu";
    options.threads = 1;
    options.max_batch = 1;
    options.batch_window_ms = 0.0;
    options.warmup_passes = 0;
    auto engine = predrecon::spm::CreateInferenceEngine(options);
    if (engine.ok()) return engine->release();
    std::fprintf(stderr, "predict_request: no SPM (%s); fuzzing validation and conversion only\n",
                 engine.status().ToString().c_str());
    return predrecon::spm::MakeUnavailableSurfacePredictor("no weights").release();
  }();
  return *predictor;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  predrecon::fuzz::QuietProtobuf();
  predrecon::v1::PredictRequest request;
  if (!request.ParseFromArray(data, static_cast<int>(size))) return 0;
  const predrecon::StopCondition stop = predrecon::StopCondition::WithTimeout(absl::Seconds(2));
  auto result = predrecon::spm::PredictFromRequest(ThePredictor(), request, predrecon::RequestLimits{}, stop);
  if (std::getenv("PREDRECON_FUZZ_VERBOSE") != nullptr) {
    std::fprintf(stderr, "%s\n", result.ok() ? "prediction" : result.status().ToString().substr(0, 200).c_str());
  }
  return 0;
}
