// predrecon-plan-offline: the coverage flight for a known building (issue 17,
// docs/offline.md). With full knowledge of the surface (a scene's true mesh,
// or the map a first flight recorded) it chooses views by set cover under the
// mission's MVS coverage model, orders them with our ATSP solver over A* path
// costs and times the flight within the dynamic limits.
//
//   predrecon-plan-offline --scene=palace --out=out/offline/palace
//   predrecon-fly --scene=palace --plan=out/offline/palace/plan.textproto --out=out/offline/palace/flight
//   predrecon-plan-offline --scene=palace --reflight=out/mission --out=out/offline/reflight
//
// Writes OUT/plan.textproto (predrecon.v1.CoveragePlan: views, the sampled
// trajectory, figures), OUT/plan.json (the figures) and the tour pictures
// (OUT/pictures/path_{top,side,oblique}.png). Exit status 0, 1 on an error
// (printed), 2 on bad usage.
#include <filesystem>
#include <fstream>
#include <iostream>
#include <string>
#include <vector>

#include "absl/flags/flag.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_format.h"
#include "client/mission.h"
#include "client/sim_platform.h"
#include "eval/pictures.h"
#include "client/offline_plan.h"
#include "client/report.h"
#include "core/cli.h"
#include "core/mission_config.h"
#include "core/proto_convert.h"
#include "sim/building_generator.h"
#include "sim/renderer.h"

ABSL_FLAG(std::string, scene, "village_house",
          "built-in scene (box_house, village_house, palace), seed:N (a procedural building) or an .obj / .ply mesh");
ABSL_FLAG(std::string, out, "out/offline", "output folder (created)");
ABSL_FLAG(std::string, config, "", "MissionConfig textproto: the fields it gives replace the defaults and the scene's bounds");
ABSL_FLAG(double, camera_pitch_deg, -17.0, "capture camera pitch, degrees (predrecon-fly's default)");
ABSL_FLAG(double, map_margin_m, 8.0, "flight bounds: the building's bounds grown by this much horizontally");
ABSL_FLAG(double, start_azimuth_deg, -90.0, "where the flight starts, as predrecon-fly's flag");
ABSL_FLAG(std::string, reflight, "",
          "a first mission's output folder (map.ply, manifest.csv): plan the re-flight for what it did not cover");
ABSL_FLAG(double, density, 4.0, "planning samples of the surface per square metre");
ABSL_FLAG(double, map_resolution_m, 0.2, "voxel size of the full-knowledge map, metres");
ABSL_FLAG(double, seed_spacing_m, 1.5, "one candidate seed per cell of this size");
ABSL_FLAG(std::vector<std::string>, view_distances_m, {},
          "candidate view distances from the surface, metres, comma-separated (empty: the planner's default)");
ABSL_FLAG(double, min_triangulation_deg, 6.0,
          "a sample counts as covered when two views see it this far apart (the mission's coverage asks 5 deg)");
ABSL_FLAG(double, max_incidence_deg, 73.0, "largest usable angle between a view and the surface normal (coverage: 75)");
ABSL_FLAG(double, coverage_tolerance, 0.005,
          "the greedy's tail is dropped while the flown coverage stays within this share of the full cover's");
ABSL_FLAG(double, core_gain_share, 0.004, "views adding this share of the surface each are the core (0: no tail by cost)");
ABSL_FLAG(int, refine_rounds, 3, "rounds of moving the toured views onto the tour's way (0: off)");
ABSL_FLAG(bool, refine_flown, true, "judge the refinement by the images along the legs");
ABSL_FLAG(int, refine_proposals, 8, "swaps tried per view under the flown model");
ABSL_FLAG(int, refine_max_loss, 5, "samples a moved view may leave uncovered");
ABSL_FLAG(double, tail_share_per_m, 0.0002, "a tail view must bring this share of the surface per metre of detour");
ABSL_FLAG(double, time_budget_s, 600, "wall-clock budget of the planning, seconds (0: none); past it, an error");
ABSL_FLAG(int, threads, 2, "worker threads (the plan is the same for any count)");
ABSL_FLAG(bool, pictures, true, "write the tour pictures (needs the scene's mesh)");

namespace {

int Fail(const absl::Status& status) {
  std::cerr << "predrecon-plan-offline: " << status << "\n";
  return 1;
}

}  // namespace

int main(int argc, char** argv) {
  predrecon::ParseCommandLine(argc, argv,
                              "Plans the coverage flight for a known building (a mesh, or a first flight's map) and "
                              "writes it for predrecon-fly --plan.\n"
                              "Usage: predrecon-plan-offline [--scene=NAME|seed:N|MESH] [--reflight=MISSION_DIR] "
                              "[--out=DIR]",
                              __FILE__);
  auto scene = predrecon::sim::LoadNamedScene(absl::GetFlag(FLAGS_scene));
  if (!scene.ok()) return Fail(scene.status());
  predrecon::v1::MissionConfig config = predrecon::client::MissionConfigForScene(
      *scene, predrecon::DefaultMissionConfig(), absl::GetFlag(FLAGS_map_margin_m));
  if (const std::string path = absl::GetFlag(FLAGS_config); !path.empty()) {
    auto loaded = predrecon::LoadMissionConfig(path, config);
    if (!loaded.ok()) return Fail(loaded.status());
    config = *loaded;
  }
  config.mutable_capture_camera()->set_pitch_rad(absl::GetFlag(FLAGS_camera_pitch_deg) * M_PI / 180.0);

  predrecon::client::OfflineFlightOptions options;
  options.surface_density_per_m2 = absl::GetFlag(FLAGS_density);
  options.map_resolution_m = absl::GetFlag(FLAGS_map_resolution_m);
  options.start_azimuth_rad = absl::GetFlag(FLAGS_start_azimuth_deg) * M_PI / 180.0;
  options.planner.seed_spacing_m = absl::GetFlag(FLAGS_seed_spacing_m);
  options.planner.threads = absl::GetFlag(FLAGS_threads);
  options.time_budget_s = absl::GetFlag(FLAGS_time_budget_s);
  options.planner.min_triangulation_angle_rad = absl::GetFlag(FLAGS_min_triangulation_deg) * M_PI / 180.0;
  options.planner.max_incidence_angle_rad = absl::GetFlag(FLAGS_max_incidence_deg) * M_PI / 180.0;
  options.planner.coverage_tolerance = absl::GetFlag(FLAGS_coverage_tolerance);
  options.planner.core_gain_share = absl::GetFlag(FLAGS_core_gain_share);
  options.planner.refine_rounds = absl::GetFlag(FLAGS_refine_rounds);
  options.planner.refine_max_loss = absl::GetFlag(FLAGS_refine_max_loss);
  options.planner.refine_flown = absl::GetFlag(FLAGS_refine_flown);
  options.planner.refine_proposals = absl::GetFlag(FLAGS_refine_proposals);
  options.planner.tail_share_per_m = absl::GetFlag(FLAGS_tail_share_per_m);
  if (const auto distances = absl::GetFlag(FLAGS_view_distances_m); !distances.empty()) {
    options.planner.view_distances_m.clear();
    for (const std::string& d : distances) {
      double value = 0;
      if (!absl::SimpleAtod(d, &value)) {
        std::cerr << "predrecon-plan-offline: --view_distances_m: not a number: '" << d << "'\n";
        return 2;
      }
      options.planner.view_distances_m.push_back(value);
    }
  }
  options.planner.path.clearance_m = config.safety_margin_m();
  options.planner.log = [](const std::string& line) { std::cout << "[plan-offline] " << line << std::endl; };
  if (options.planner.threads < 1) {
    std::cerr << "predrecon-plan-offline: --threads must be >= 1\n";
    return 2;
  }

  const std::string reflight = absl::GetFlag(FLAGS_reflight);
  auto plan = reflight.empty() ? predrecon::client::PlanOfflineForScene(*scene, config, options)
                               : predrecon::client::PlanReflight(reflight, config, options);
  if (!plan.ok()) return Fail(plan.status());

  const std::string out = absl::GetFlag(FLAGS_out);
  std::error_code ec;
  std::filesystem::create_directories(out, ec);
  if (ec) return Fail(absl::UnavailableError("cannot create " + out + ": " + ec.message()));
  if (absl::Status s = predrecon::client::WriteCoveragePlan(*plan, out + "/plan.textproto"); !s.ok()) return Fail(s);
  const predrecon::v1::CoveragePlanStats& st = plan->stats();
  {
    std::ofstream j(out + "/plan.json");
    j << absl::StrFormat(
        "{\n  \"source\": \"%s\",\n  \"views\": %d,\n  \"path_length_m\": %.2f,\n  \"duration_s\": %.1f,\n"
        "  \"surface_samples\": %u,\n  \"target_samples\": %u,\n  \"coverable_samples\": %u,\n"
        "  \"covered_samples\": %u,\n  \"flown_covered_samples\": %u,\n  \"candidates\": %u,\n  \"unreachable_legs\": %u,\n  \"planning_s\": %.2f,\n"
        "  \"prior_covered_share\": %.4f,\n  \"expected_covered_share\": %.4f\n}\n",
        plan->source(), plan->views_size(), st.path_length_m(), st.duration_s(), st.surface_samples(),
        st.target_samples(), st.coverable_samples(), st.covered_samples(), st.flown_covered_samples(), st.candidates(), st.unreachable_legs(),
        st.planning_s(), st.prior_covered_share(), st.expected_covered_share());
    if (!j) return Fail(absl::UnavailableError("cannot write " + out + "/plan.json"));
  }
  if (absl::GetFlag(FLAGS_pictures)) {
    auto world = predrecon::sim::Renderer::Create(*scene);
    if (!world.ok()) return Fail(world.status());
    std::vector<Eigen::Vector3d> path, views;
    const auto& p = plan->trajectory().sample_positions_m();
    for (int k = 0; k + 2 < p.size(); k += 3) path.emplace_back(p[k], p[k + 1], p[k + 2]);
    for (const auto& v : plan->views()) views.push_back(predrecon::FromProto(v.pose().position_m()));
    const std::string caption = absl::StrFormat("offline plan, %s: %d views, %.0f m, %.0f s", scene->name,
                                                plan->views_size(), st.path_length_m(), st.duration_s());
    if (absl::Status s = predrecon::eval::WritePathPictures(*world, *scene, path, views, caption, out + "/pictures");
        !s.ok()) {
      return Fail(s);
    }
  }
  std::cout << absl::StrFormat(
                   "[plan-offline] %s: %d views, %.1f m, %.0f s; of the %u samples to cover, the views cover %u and the "
                   "images along the flight %u (model)%s; wrote %s/plan.textproto\n",
                   plan->source(), plan->views_size(), st.path_length_m(), st.duration_s(), st.target_samples(),
                   st.covered_samples(), st.flown_covered_samples(),
                   reflight.empty() ? ""
                                    : absl::StrFormat(", first flight %.1f %%", 100.0 * st.prior_covered_share()),
                   out);
  return 0;
}
