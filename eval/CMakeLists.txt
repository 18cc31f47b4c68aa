# eval: what only a simulation (or a ground truth) can tell about a flight.
# predrecon_eval: the coverage of the true surface by the captured images, the
# oracle "prediction" (the true surface), the pictures of a flight over the
# true scene. eval/recon: the reconstruction's quality (dense MVS with the
# known poses, Tanks-and-Temples metrics). The flight client's simulator
# platform (client/sim_platform.h) and the benchmark tools use them; the
# mission loop itself does not.
find_package(OpenCV REQUIRED COMPONENTS core imgproc)

add_library(predrecon_eval STATIC
  coverage.cc
  oracle_predictor.cc
  pictures.cc)
target_include_directories(predrecon_eval PUBLIC ${PROJECT_SOURCE_DIR})
target_include_directories(predrecon_eval SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})
target_link_libraries(predrecon_eval
  PUBLIC predrecon_core predrecon_sim predrecon_spm absl::status absl::statusor absl::strings absl::str_format
  PRIVATE ${OpenCV_LIBS})

add_subdirectory(recon)
