# spm_service: the surface prediction module. predrecon_spm is the algorithm
# side (no gRPC); predrecon_spm_grpc is the thin SurfacePrediction adapter.
add_library(predrecon_spm STATIC surface_predictor.cc)
target_link_libraries(predrecon_spm PUBLIC predrecon_core)

add_library(predrecon_spm_grpc STATIC spm_grpc_service.cc)
target_link_libraries(predrecon_spm_grpc PUBLIC predrecon_spm predrecon_grpc predrecon_core_grpc)
