# Tests of the surface prediction module (issue 4).
predrecon_add_test(spm_network_test network_test.cc predrecon_spm_net)
predrecon_add_test(spm_dataset_test dataset_test.cc predrecon_spm_data)
predrecon_add_test(spm_baselines_test baselines_test.cc predrecon_spm_baselines)
predrecon_add_test(spm_inference_engine_test inference_engine_test.cc predrecon_spm_engine absl::synchronization)
