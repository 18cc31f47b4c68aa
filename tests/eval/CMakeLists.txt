# Tests of eval/ (tests/eval/<module>_test.cc, tests/eval/recon/...), with
# predrecon_add_test from tests/CMakeLists.txt.
predrecon_add_test(eval_coverage_test coverage_test.cc predrecon_eval)
# Reconstruction quality (issue 7): metrics and the CPU MVS on a rendered orbit.
predrecon_add_test(recon_metrics_test recon/recon_metrics_test.cc predrecon_recon predrecon_sim)
predrecon_add_test(recon_mvs_test recon/recon_mvs_test.cc predrecon_recon predrecon_sim predrecon_client)
# The benchmark's report merging and plots.
predrecon_add_test(report_json_test recon/report_json_test.cc predrecon_recon)
find_package(OpenCV REQUIRED COMPONENTS core imgcodecs)
predrecon_add_test(plot_test recon/plot_test.cc predrecon_recon ${OpenCV_LIBS})
target_include_directories(plot_test SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})

