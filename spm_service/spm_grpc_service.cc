#include "spm_service/spm_grpc_service.h"

#include "absl/time/clock.h"
#include "core/grpc/grpc_status.h"
#include "core/proto_convert.h"
#include "core/status_macros.h"

namespace predrecon::spm {

absl::StatusOr<v1::PredictResponse> PredictFromRequest(SurfacePredictor& predictor, const v1::PredictRequest& request,
                                                       const RequestLimits& limits, const StopCondition& stop) {
  RETURN_IF_ERROR(ValidatePredictRequest(request, limits));
  RETURN_IF_ERROR(stop.Check("prediction"));

  PredictionInput input;
  input.drone_id = request.drone_id();
  auto cloud = FromProto(request.partial_surface(), "partial_surface");
  if (!cloud.ok()) return cloud.status();
  input.partial_surface = std::move(*cloud);
  if (request.has_pose()) input.pose = FromProto(request.pose());

  absl::StatusOr<Prediction> prediction = predictor.Predict(input, stop);
  if (!prediction.ok()) return prediction.status();

  v1::PredictResponse response;
  response.set_request_id(request.request_id());
  *response.mutable_predicted_surface() = ToProto(prediction->predicted_surface);
  response.set_input_points(prediction->input_points);
  response.set_predicted_points(prediction->predicted_points);
  ToProto(prediction->extent_m, response.mutable_estimated_extent_m());
  response.set_estimated_scale_m(prediction->scale_m);
  ToProto(prediction->centroid_m, response.mutable_centroid_m());
  absl::StatusOr<ModelDescription> model = predictor.Describe();
  if (model.ok()) {
    response.set_model_id(model->model_id);
    response.set_model_version(model->model_version);
  }
  auto* t = response.mutable_timings();
  t->set_queue_ms(prediction->queue_ms);
  t->set_preprocess_ms(prediction->preprocess_ms);
  t->set_inference_ms(prediction->inference_ms);
  t->set_batch_size(prediction->batch_size);
  return response;
}

grpc::Status SurfacePredictionService::Predict(grpc::ServerContext* context, const v1::PredictRequest* request,
                                               v1::PredictResponse* response) {
  const absl::Time received = absl::Now();
  absl::StatusOr<v1::PredictResponse> answer =
      PredictFromRequest(*predictor_, *request, limits_, StopConditionFor(context));
  if (!answer.ok()) return ToGrpcStatus(answer.status());
  *response = std::move(*answer);
  response->mutable_timings()->set_total_ms(absl::ToDoubleMilliseconds(absl::Now() - received));
  return grpc::Status::OK;
}

grpc::Status SurfacePredictionService::GetModelInfo(grpc::ServerContext* context, const v1::GetModelInfoRequest*,
                                                    v1::ModelInfo* response) {
  absl::StatusOr<ModelDescription> model = predictor_->Describe();
  if (!model.ok()) return ToGrpcStatus(model.status());
  response->set_model_id(model->model_id);
  response->set_model_version(model->model_version);
  response->set_architecture(model->architecture);
  response->set_parameters(model->parameters);
  response->set_input_points(model->input_points);
  response->set_output_points(model->output_points);
  response->set_device(model->device);
  response->set_threads(model->threads);
  response->set_max_batch_size(model->max_batch_size);
  response->set_batch_window_ms(model->batch_window_ms);
  return grpc::Status::OK;
}

}  // namespace predrecon::spm
