# spm_service: the surface prediction module. predrecon_spm is the algorithm
# side (no gRPC); predrecon_spm_grpc is the thin SurfacePrediction adapter.
add_library(predrecon_spm STATIC surface_predictor.cc)
target_link_libraries(predrecon_spm PUBLIC predrecon_core)

add_library(predrecon_spm_grpc STATIC spm_grpc_service.cc)
target_link_libraries(predrecon_spm_grpc PUBLIC predrecon_spm predrecon_grpc predrecon_core_grpc)

# The SPM / PCN networks on LibTorch (issue 4). Torch stays in these .cc
# files and spm_service/internal/ (about 12 s per translation unit).
find_package(Torch REQUIRED GLOBAL)
add_library(predrecon_spm_net STATIC network.cc training.cc)
target_link_libraries(predrecon_spm_net PUBLIC predrecon_core ${TORCH_LIBRARIES} absl::strings absl::status absl::statusor
  PRIVATE ZLIB::ZLIB)

# SPM training data shards (torch-free).
add_library(predrecon_spm_data STATIC dataset.cc)
target_link_libraries(predrecon_spm_data PUBLIC predrecon_core absl::strings absl::status absl::statusor)

# Geometric completion baselines for the evaluation (torch-free).
add_library(predrecon_spm_baselines STATIC baselines.cc)
target_link_libraries(predrecon_spm_baselines PUBLIC predrecon_core absl::flat_hash_map)

# Scores of a completion on the unseen part (torch-free).
add_library(predrecon_spm_metrics STATIC completion_metrics.cc)
target_link_libraries(predrecon_spm_metrics PUBLIC predrecon_core absl::flat_hash_map)

# The inference engine (issue 4): loads a network, warms it up, batches
# concurrent Predict calls. Its header is torch-free; linking it brings Torch.
add_library(predrecon_spm_engine STATIC inference_engine.cc)
target_link_libraries(predrecon_spm_engine PUBLIC predrecon_spm predrecon_spm_net absl::synchronization absl::time)
