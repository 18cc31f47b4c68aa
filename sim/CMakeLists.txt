# sim: scenes (procedural buildings, OBJ/PLY meshes), Embree depth and colour
# cameras, UAV motion, ground truth. Embree and OpenCV stay private (pimpl).
find_package(embree 3 CONFIG REQUIRED)
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs)

add_library(predrecon_sim STATIC
  mesh.cc
  scene.cc
  building_generator.cc
  renderer.cc
  views.cc
  uav.cc
  ground_truth.cc
  internal/texture.cc)
target_include_directories(predrecon_sim PUBLIC ${PROJECT_SOURCE_DIR})
target_include_directories(predrecon_sim SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})
target_link_libraries(predrecon_sim
  PUBLIC predrecon_core predrecon_image_io Eigen3::Eigen absl::status absl::statusor absl::strings
  PRIVATE embree ${OpenCV_LIBS} Threads::Threads)
