// predrecon-scene: lists, renders and exports the simulator's scenes, and
// times the simulated cameras.
//
//   predrecon-scene --list                          built-in scenes and their sizes
//   predrecon-scene --scene=palace --out=DIR        top/side/oblique PNGs + scene.ply + scene.obj
//   predrecon-scene --scene=house.obj --out=DIR     any OBJ / PLY building
//   predrecon-scene --seed=42 --out=DIR             a random procedural building
//   predrecon-scene --bench [--scene=palace]        median render times (depth 640x480, colour 1280x720)
//
// Exit status: 0 on success, 1 on an error (printed to stderr), 2 on bad usage.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <thread>
#include <string>
#include <vector>

#include "absl/flags/flag.h"
#include "absl/status/statusor.h"
#include "absl/strings/str_cat.h"
#include "core/camera.h"
#include "core/cli.h"
#include "sim/building_generator.h"
#include "sim/mesh.h"
#include "sim/renderer.h"
#include "sim/scene.h"
#include "sim/views.h"

ABSL_FLAG(bool, list, false, "print the built-in scenes with their sizes and exit");
ABSL_FLAG(std::string, scene, "", "built-in scene name (see --list) or an .obj / .ply mesh file");
ABSL_FLAG(int64_t, seed, -1, "render the random procedural building of this seed (>= 0) instead of --scene");
ABSL_FLAG(std::string, out, "", "output folder for the PNG views and the PLY / OBJ mesh (created if missing)");
ABSL_FLAG(bool, place_on_ground, true, "for mesh files: centre on x = y = 0 and put the lowest point on z = 0");
ABSL_FLAG(int, width_px, 1280, "width of the colour views, pixels");
ABSL_FLAG(int, height_px, 720, "height of the colour views, pixels");
ABSL_FLAG(bool, depth, false, "also write 16-bit depth PNGs (millimetres) of the views");
ABSL_FLAG(bool, bench, false,
          "time the cameras on --scene (default palace) 8 m in front of it: median of 20 depth renders "
          "(640x480) and 10 colour renders (1280x720); with --out, also writes the view as NAME_bench.png");
ABSL_FLAG(int, threads, 0, "render threads; 0: all hardware threads");

namespace {

using predrecon::sim::Scene;

absl::StatusOr<Scene> LoadScene(const std::string& scene, int64_t seed) {
  return predrecon::sim::LoadNamedScene(scene.empty() ? "palace" : scene, seed, absl::GetFlag(FLAGS_place_on_ground));
}

std::string Size(const predrecon::Bounds3d& b) {
  const Eigen::Vector3d s = b.sizes();
  char buf[96];
  std::snprintf(buf, sizeof(buf), "%.1f x %.1f x %.1f m", s.x(), s.y(), s.z());
  return buf;
}

double MedianMs(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

int Bench(const Scene& scene) {
  predrecon::sim::RendererOptions options;
  options.num_threads = absl::GetFlag(FLAGS_threads);
  const auto t0 = std::chrono::steady_clock::now();
  auto renderer = predrecon::sim::Renderer::Create(scene, options);
  const double build_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  if (!renderer.ok()) {
    std::cerr << "predrecon-scene: " << renderer.status() << "\n";
    return 1;
  }
  // 8 m in front of the front face (-y), 6 m up, looking at the facade's centre.
  const auto& b = scene.target_bounds;
  const Eigen::Vector3d eye(b.center().x(), b.min().y() - 8.0, 6.0);
  const Eigen::Vector3d at(b.center().x(), b.min().y(), 5.0);
  const Eigen::Isometry3d T_W_C = predrecon::sim::LookAt(eye, at);
  const predrecon::PinholeCamera depth_cam;  // 640 x 480, 60 degrees, 11 m
  const predrecon::PinholeCamera color_cam =
      predrecon::PinholeCamera::FromFov(1280, 720, 80.0 * M_PI / 180.0, 60.0 * M_PI / 180.0, 0.25, 100.0);
  std::vector<double> depth_ms, color_ms;
  std::size_t valid = 0;
  for (int i = 0; i < 21; ++i) {
    const auto s = std::chrono::steady_clock::now();
    auto frame = renderer->RenderDepth(depth_cam, T_W_C);
    const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - s).count();
    if (!frame.ok()) {
      std::cerr << "predrecon-scene: " << frame.status() << "\n";
      return 1;
    }
    if (i == 0) {
      valid = std::count_if(frame->depth_m.begin(), frame->depth_m.end(), [](float z) { return z > 0; });
      continue;  // warm-up
    }
    depth_ms.push_back(ms);
  }
  for (int i = 0; i < 11; ++i) {
    const auto s = std::chrono::steady_clock::now();
    auto image = renderer->RenderColor(color_cam, T_W_C);
    const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - s).count();
    if (!image.ok()) {
      std::cerr << "predrecon-scene: " << image.status() << "\n";
      return 1;
    }
    if (i > 0) color_ms.push_back(ms);
    if (i == 0 && !absl::GetFlag(FLAGS_out).empty()) {
      const std::string path = absl::StrCat(absl::GetFlag(FLAGS_out), "/", scene.name, "_bench.png");
      if (absl::Status st = predrecon::sim::WritePng(path, *image); !st.ok()) {
        std::cerr << "predrecon-scene: " << st << "\n";
        return 1;
      }
    }
  }
  std::printf("scene %s (%zu triangles, %s), renderer build %.1f ms, threads %d\n", scene.name.c_str(),
              scene.target.num_triangles(), Size(b).c_str(), build_ms,
              options.num_threads > 0 ? options.num_threads : static_cast<int>(std::thread::hardware_concurrency()));
  std::printf("depth 640x480:   median %.2f ms over %zu renders (%.1f%% pixels with depth)\n", MedianMs(depth_ms),
              depth_ms.size(), 100.0 * valid / depth_cam.pixel_count());
  std::printf("colour 1280x720: median %.2f ms over %zu renders\n", MedianMs(color_ms), color_ms.size());
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  predrecon::ParseCommandLine(argc, argv,
                              "Lists, renders and exports the simulator's scenes; times the cameras.\n"
                              "Usage: predrecon-scene --list\n"
                              "       predrecon-scene --scene=NAME|MESH.obj|MESH.ply --out=DIR [--depth]\n"
                              "       predrecon-scene --seed=N --out=DIR\n"
                              "       predrecon-scene --bench [--scene=NAME]",
                              "tools/scene_main.cc");
  if (absl::GetFlag(FLAGS_list)) {
    for (const std::string& name : predrecon::sim::BuiltInSceneNames()) {
      auto scene = predrecon::sim::BuiltInScene(name);
      if (!scene.ok()) {
        std::cerr << "predrecon-scene: " << scene.status() << "\n";
        return 1;
      }
      std::printf("%-14s %s  %zu triangles\n", name.c_str(), Size(scene->target_bounds).c_str(),
                  scene->target.num_triangles());
    }
    return 0;
  }
  const int64_t seed = absl::GetFlag(FLAGS_seed);
  auto scene = LoadScene(absl::GetFlag(FLAGS_scene), seed);
  if (!scene.ok()) {
    std::cerr << "predrecon-scene: " << scene.status() << "\n";
    return 1;
  }
  if (absl::GetFlag(FLAGS_bench)) return Bench(*scene);

  const std::string out = absl::GetFlag(FLAGS_out);
  if (out.empty()) {
    std::cerr << "predrecon-scene: give --out=DIR (or --list, or --bench); --help lists the flags\n";
    return 2;
  }
  std::error_code ec;
  std::filesystem::create_directories(out, ec);
  if (ec) {
    std::cerr << "predrecon-scene: cannot create " << out << ": " << ec.message() << "\n";
    return 1;
  }
  predrecon::sim::RendererOptions options;
  options.num_threads = absl::GetFlag(FLAGS_threads);
  auto renderer = predrecon::sim::Renderer::Create(*scene, options);
  if (!renderer.ok()) {
    std::cerr << "predrecon-scene: " << renderer.status() << "\n";
    return 1;
  }
  const int w = absl::GetFlag(FLAGS_width_px), h = absl::GetFlag(FLAGS_height_px);
  // The capture camera of the paper: 80 x 60 degrees.
  predrecon::PinholeCamera camera =
      predrecon::PinholeCamera::FromFov(w, h, 80.0 * M_PI / 180.0, 60.0 * M_PI / 180.0, 0.25, 1000.0);
  std::printf("scene %s: %s, %zu triangles\n", scene->name.c_str(), Size(scene->target_bounds).c_str(),
              scene->target.num_triangles());
  for (const auto& view : predrecon::sim::OverviewViews(scene->target_bounds, camera)) {
    auto image = renderer->RenderColor(camera, view.T_W_C);
    if (!image.ok()) {
      std::cerr << "predrecon-scene: " << image.status() << "\n";
      return 1;
    }
    const std::string path = absl::StrCat(out, "/", scene->name, "_", view.name, ".png");
    if (absl::Status s = predrecon::sim::WritePng(path, *image); !s.ok()) {
      std::cerr << "predrecon-scene: " << s << "\n";
      return 1;
    }
    std::printf("wrote %s\n", path.c_str());
    if (absl::GetFlag(FLAGS_depth)) {
      auto frame = renderer->RenderDepth(camera, view.T_W_C);
      const std::string dpath = absl::StrCat(out, "/", scene->name, "_", view.name, "_depth.png");
      absl::Status s = frame.ok() ? predrecon::sim::WriteDepthPng(dpath, *frame) : frame.status();
      if (!s.ok()) {
        std::cerr << "predrecon-scene: " << s << "\n";
        return 1;
      }
      std::printf("wrote %s\n", dpath.c_str());
    }
  }
  for (const char* ext : {"ply", "obj"}) {
    const std::string path = absl::StrCat(out, "/", scene->name, ".", ext);
    const absl::Status s = std::string(ext) == "ply" ? predrecon::sim::WritePly(scene->target, path)
                                                     : predrecon::sim::WriteObj(scene->target, path);
    if (!s.ok()) {
      std::cerr << "predrecon-scene: " << s << "\n";
      return 1;
    }
    std::printf("wrote %s\n", path.c_str());
  }
  return 0;
}
