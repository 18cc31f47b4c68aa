# Tests of the surface prediction module (issue 4).
predrecon_add_test(spm_network_test network_test.cc predrecon_spm_net)
predrecon_add_test(spm_dataset_test dataset_test.cc predrecon_spm_data)
predrecon_add_test(spm_baselines_test baselines_test.cc predrecon_spm_baselines)
predrecon_add_test(spm_inference_engine_test inference_engine_test.cc predrecon_spm_engine absl::synchronization)
predrecon_add_test(spm_shipped_weights_test shipped_weights_test.cc predrecon_spm_net predrecon_spm_data
                   predrecon_spm_baselines predrecon_spm_metrics)
target_compile_definitions(spm_shipped_weights_test PRIVATE PREDRECON_MODELS_DIR="${PROJECT_SOURCE_DIR}/models"
  PREDRECON_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
predrecon_add_test(spm_completion_metrics_test completion_metrics_test.cc predrecon_spm_metrics)
