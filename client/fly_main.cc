// predrecon-fly: the flight client. One simulated drone flies a
// reconstruction mission around a scene: depth -> VoxelMap -> Predict -> Plan
// -> fly -> capture -> replan, then writes the dataset and the report.
//
//   predrecon-fly                                   the default scene, embedded services
//   predrecon-fly --scene=palace --out=out/palace   another built-in scene or an OBJ/PLY mesh
//   predrecon-fly --planner=HOST:PORT --spm=HOST:PORT   remote services (predrecon-server)
//   predrecon-fly --spm=oracle                      the ground truth as the "prediction"
//
// Exit status: 0 when the mission ended (complete or a budget used up), 1 on
// an error (printed to stderr), 2 on bad usage. docs/mission.md has the flags,
// the outputs and the report's fields.
#include <cmath>
#include <filesystem>
#include <iostream>
#include <memory>
#include <string>

#include <google/protobuf/text_format.h>

#include "absl/flags/flag.h"
#include "absl/strings/str_cat.h"
#include "client/mission.h"
#include "client/sim_platform.h"
#include "eval/oracle_predictor.h"
#include "spm_service/inference_engine.h"
#include "client/services.h"
#include "core/cli.h"
#include "core/grpc/channel_security_flags.h"
#include "client/offline_plan.h"
#include "core/mission_config.h"
#include "core/proto_convert.h"
#include "core/validation.h"
#include "sim/building_generator.h"
#include "sim/ground_truth.h"
#include "sim/renderer.h"
#include "sim/scene.h"

ABSL_FLAG(std::string, scene, "village_house",
          "built-in scene (box_house, village_house, palace) or an .obj / .ply building mesh (metres, z up)");
ABSL_FLAG(int64_t, seed, -1, "fly around the random procedural building of this seed (>= 0) instead of --scene");
ABSL_FLAG(std::string, out, "out/mission", "output folder (created; earlier images and predictions in it are removed)");
ABSL_FLAG(std::string, resume, "",
          "go on with the mission an interrupted run (a crash, a kill) left in this folder, instead of starting one "
          "(give the same flags as then; --out is this folder)");
ABSL_FLAG(std::string, planner, "", "Planner service address (HOST:PORT or a gRPC target); empty: embedded");
ABSL_FLAG(std::string, spm_weights, "models/spm.weights",
          "weights of the embedded SPM (spm_service inference engine); a missing file at the default path means no "
          "SPM (exploration), a missing file given explicitly is an error; 'none': no SPM");
ABSL_FLAG(int, spm_threads, 1,
          "LibTorch threads of the embedded SPM (1: the planner and the renderer need the other core)");
ABSL_FLAG(std::string, spm, "",
          "SurfacePrediction service address; empty: embedded; 'oracle': the simulator's ground truth stands in "
          "for the prediction (an upper bound, not an SPM)");
ABSL_FLAG(std::string, config, "",
          "MissionConfig textproto (deploy/configs/): the fields it gives replace the defaults and the scene's bounds");
ABSL_FLAG(double, camera_pitch_deg, -17.0,
          "pitch of the capture camera (and of the depth camera, which shares its view), degrees, < 0 looks down; "
          "replaces the config's. A level camera sees flat roofs only at grazing angles");
ABSL_FLAG(std::string, planner_params, "",
          "PlannerParams overrides in protobuf text format, e.g. \"max_global_clusters: 20 astar_time_budget_ms: 2\"");
ABSL_FLAG(std::string, drone_id, "drone-1", "drone id sent with every request");
ABSL_FLAG(std::string, prior, "predicted",
          "what the coverage planner covers: 'predicted' (SurfacePrediction, exploring while there is none), "
          "'observed_map' (the map's own surface: coverage without a prediction) or 'orbit_map' (a predefined orbit "
          "first, then its map as a fixed coarse model: explore-then-exploit); the last two call no SPM");
ABSL_FLAG(bool, orbit_first, false, "fly the predefined orbit after the take-off (implied by --prior=orbit_map)");
ABSL_FLAG(double, orbit_standoff_m, 6.0, "distance of the predefined orbit from the building's footprint, metres");
ABSL_FLAG(double, orbit_height_share, 0.6, "height of the predefined orbit, share of the building's height");
ABSL_FLAG(double, start_azimuth_deg, -90,
          "where the drone starts: direction from the building's centre, degrees about +z (-90: the -y side)");
ABSL_FLAG(std::string, method, "", "name of the method flown, for the report and the recording (empty: derived)");
ABSL_FLAG(double, max_flight_time_s, 1800, "mission-time budget, seconds of simulated flight");
ABSL_FLAG(double, max_path_length_m, 2000, "path-length budget, metres (0: none)");
ABSL_FLAG(double, max_wall_time_s, 0, "wall-clock budget, seconds (0: none)");
ABSL_FLAG(int, max_cycles, 0, "planning-cycle budget (0: none)");
ABSL_FLAG(int, max_failed_cycles, 15, "stop after this many planning cycles in a row without a trajectory (0: never)");
ABSL_FLAG(double, planner_outage_s, 60,
          "a planner that cannot be reached (UNAVAILABLE, DEADLINE_EXCEEDED, RESOURCE_EXHAUSTED): hold position and "
          "retry with backoff on the wall clock for up to this many seconds, then end the mission hovering");
ABSL_FLAG(double, planner_retry_max_s, 4, "longest wait between retries of an unreachable planner, wall seconds");
ABSL_FLAG(double, max_stall_s, 180,
          "stop when the planner's uncovered surface has not shrunk for this long, mission seconds (0: never)");
ABSL_FLAG(double, replan_period_s, 8.0, "replan at least this often, seconds of mission time");
ABSL_FLAG(double, predict_period_s, 2.0, "seconds of mission time between surface predictions");
ABSL_FLAG(double, plan_timeout_s, 60, "deadline of each Plan call, seconds");
ABSL_FLAG(double, compute_time_scale, 0.0,
          "> 0: measured compute time counts as flight time times this factor (realism; depends on load); "
          "0: the fixed latencies below (the same figures on every run)");
ABSL_FLAG(double, safety_horizon_s, 4.0,
          "safety monitor: seconds of the trajectory ahead checked against the map at every depth frame; when "
          "unsafe the drone brakes, holds and replans (0: off)");
ABSL_FLAG(double, safety_clearance_m, 0.28, "safety monitor: closer than this to an occupied voxel is unsafe, metres");
ABSL_FLAG(double, plan_latency_s, 0.13, "mission time a Plan call takes when compute_time_scale is 0, seconds");
ABSL_FLAG(double, predict_latency_s, 0.02, "mission time a Predict call takes when compute_time_scale is 0, seconds");
ABSL_FLAG(int, image_width, 640, "width of the captured images, pixels (the paper: 1280)");
ABSL_FLAG(int, image_height, 360, "height of the captured images, pixels (the paper: 720)");
ABSL_FLAG(double, capture_period_s, 0.4, "a picture every this many seconds while moving");
ABSL_FLAG(double, capture_distance_m, 0, "also a picture after moving this far (0: off)");
ABSL_FLAG(double, capture_angle_deg, 0, "also a picture after turning this much (0: off)");
ABSL_FLAG(bool, write_images, true, "write the captured PNGs (off: poses, COLMAP model and coverage only)");
ABSL_FLAG(double, depth_period_s, 0.4, "seconds of mission time between depth frames");
ABSL_FLAG(int, depth_stride, 1, "integrate every n-th depth pixel along rows and columns");
ABSL_FLAG(double, map_margin_m, 8.0, "flight bounds: the building's bounds grown by this much horizontally");
ABSL_FLAG(double, coverage_density, 10.0, "ground-truth samples per square metre for the coverage figure");
ABSL_FLAG(bool, snapshot_deltas, true,
          "send the map as a delta against the last snapshot the planner answered (false: the whole map every cycle)");
ABSL_FLAG(bool, record, true, "record every planning request in OUT/mission.prmission");
ABSL_FLAG(bool, pictures, true, "write the path and coverage pictures");
ABSL_FLAG(int, prediction_every, 1, "write every n-th prediction as PLY (0: none)");
ABSL_FLAG(double, progress_period_s, 10, "seconds of mission time between progress lines (0: none)");
ABSL_FLAG(bool, log_cycles, false, "print one line per planning cycle (status, planner message, compute time)");
ABSL_FLAG(std::string, plan, "",
          "fly this offline coverage plan (predrecon-plan-offline) instead of planning online; its config and start "
          "replace --config, --camera_pitch_deg and the default start");
ABSL_FLAG(double, connect_timeout_s, 5, "how long to wait for a remote service, seconds");

namespace {

absl::StatusOr<predrecon::sim::Scene> LoadScene() {
  return predrecon::sim::LoadNamedScene(absl::GetFlag(FLAGS_scene), absl::GetFlag(FLAGS_seed));
}

int Fail(const absl::Status& status) {
  std::cerr << "predrecon-fly: " << status << "\n";
  return 1;
}

}  // namespace

int main(int argc, char** argv) {
  predrecon::ParseCommandLine(argc, argv,
                              "Flies a simulated reconstruction mission around a building and writes the images, a "
                              "COLMAP model and a report.\n"
                              "Usage: predrecon-fly [--scene=NAME|MESH] [--out=DIR] [--planner=ADDR] [--spm=ADDR|oracle]",
                              "client/fly_main.cc");
  auto scene = LoadScene();
  if (!scene.ok()) return Fail(scene.status());

  // The scene's bounds on the defaults; a --config file overrides whatever fields it gives.
  predrecon::client::MissionOptions options;
  options.config = predrecon::client::MissionConfigForScene(*scene, predrecon::DefaultMissionConfig(),
                                                            absl::GetFlag(FLAGS_map_margin_m));
  if (const std::string path = absl::GetFlag(FLAGS_config); !path.empty()) {
    auto loaded = predrecon::LoadMissionConfig(path, options.config);
    if (!loaded.ok()) return Fail(loaded.status());
    options.config = *loaded;
  }
  options.config.mutable_capture_camera()->set_pitch_rad(absl::GetFlag(FLAGS_camera_pitch_deg) * M_PI / 180.0);
  if (const std::string text = absl::GetFlag(FLAGS_planner_params); !text.empty()) {
    if (!google::protobuf::TextFormat::ParseFromString(text, &options.planner_params)) {
      std::cerr << "predrecon-fly: --planner_params is not a PlannerParams text proto: " << text << "\n";
      return 2;
    }
    if (absl::Status s = predrecon::ValidatePlannerParams(options.planner_params, "planner_params"); !s.ok()) {
      std::cerr << "predrecon-fly: --" << s.message() << "\n";
      return 2;
    }
  }
  options.drone_id = absl::GetFlag(FLAGS_drone_id);
  options.method = absl::GetFlag(FLAGS_method);
  if (const std::string prior = absl::GetFlag(FLAGS_prior); prior == "predicted") {
    options.prior = predrecon::client::PriorSource::kPredicted;
  } else if (prior == "observed_map") {
    options.prior = predrecon::client::PriorSource::kObservedMap;
  } else if (prior == "orbit_map") {
    options.prior = predrecon::client::PriorSource::kOrbitMap;
  } else {
    std::cerr << "predrecon-fly: --prior must be predicted, observed_map or orbit_map, not '" << prior << "'\n";
    return 2;
  }
  options.orbit_first = absl::GetFlag(FLAGS_orbit_first) || options.prior == predrecon::client::PriorSource::kOrbitMap;
  if (const std::string path = absl::GetFlag(FLAGS_plan); !path.empty()) {
    auto plan = predrecon::client::ReadCoveragePlan(path);
    if (!plan.ok()) return Fail(plan.status());
    options.config = plan->config();
    options.plan = plan->trajectory();
    options.start_pose = predrecon::FromProto(plan->start());
    options.prior = predrecon::client::PriorSource::kObservedMap;  // no SPM: nothing is planned online
    options.orbit_first = false;
  }
  options.orbit.standoff_m = absl::GetFlag(FLAGS_orbit_standoff_m);
  options.orbit.height_share = absl::GetFlag(FLAGS_orbit_height_share);
  options.start_azimuth_rad = absl::GetFlag(FLAGS_start_azimuth_deg) * M_PI / 180.0;
  options.out_dir = absl::GetFlag(FLAGS_out);
  if (const std::string resume = absl::GetFlag(FLAGS_resume); !resume.empty()) {
    options.out_dir = resume;
    options.resume = true;
  }
  options.max_flight_time_s = absl::GetFlag(FLAGS_max_flight_time_s);
  options.max_path_length_m = absl::GetFlag(FLAGS_max_path_length_m);
  options.max_wall_time_s = absl::GetFlag(FLAGS_max_wall_time_s);
  options.max_cycles = absl::GetFlag(FLAGS_max_cycles);
  options.max_failed_cycles = absl::GetFlag(FLAGS_max_failed_cycles);
  options.planner_outage_s = absl::GetFlag(FLAGS_planner_outage_s);
  options.planner_retry_max_s = absl::GetFlag(FLAGS_planner_retry_max_s);
  options.max_stall_s = absl::GetFlag(FLAGS_max_stall_s);
  options.replan_period_s = absl::GetFlag(FLAGS_replan_period_s);
  options.predict_period_s = absl::GetFlag(FLAGS_predict_period_s);
  options.plan_timeout_s = absl::GetFlag(FLAGS_plan_timeout_s);
  options.compute_time_scale = absl::GetFlag(FLAGS_compute_time_scale);
  options.plan_latency_s = absl::GetFlag(FLAGS_plan_latency_s);
  options.safety.horizon_s = absl::GetFlag(FLAGS_safety_horizon_s);
  options.safety.clearance_m = absl::GetFlag(FLAGS_safety_clearance_m);
  options.predict_latency_s = absl::GetFlag(FLAGS_predict_latency_s);
  options.capture.width_px = absl::GetFlag(FLAGS_image_width);
  options.capture.height_px = absl::GetFlag(FLAGS_image_height);
  options.capture.period_s = absl::GetFlag(FLAGS_capture_period_s);
  options.capture.distance_m = absl::GetFlag(FLAGS_capture_distance_m);
  options.capture.angle_rad = absl::GetFlag(FLAGS_capture_angle_deg) * M_PI / 180.0;
  options.capture.write_images = absl::GetFlag(FLAGS_write_images);
  options.depth_period_s = absl::GetFlag(FLAGS_depth_period_s);
  options.depth_pixel_stride = absl::GetFlag(FLAGS_depth_stride);
  options.coverage.points_per_m2 = absl::GetFlag(FLAGS_coverage_density);
  options.record = absl::GetFlag(FLAGS_record);
  options.snapshot_deltas = absl::GetFlag(FLAGS_snapshot_deltas);
  options.write_pictures = absl::GetFlag(FLAGS_pictures);
  options.prediction_every = absl::GetFlag(FLAGS_prediction_every);
  options.progress_period_s = absl::GetFlag(FLAGS_progress_period_s);
  options.log_cycles = absl::GetFlag(FLAGS_log_cycles);
  if (absl::Status s = options.Validate(); !s.ok()) {
    std::cerr << "predrecon-fly: " << s.message() << "\n";
    return 2;
  }

  predrecon::client::ServiceOptions service_options;
  service_options.planner_address = absl::GetFlag(FLAGS_planner);
  service_options.spm_address = absl::GetFlag(FLAGS_spm);
  service_options.connect_timeout = absl::Seconds(absl::GetFlag(FLAGS_connect_timeout_s));
  service_options.security = predrecon::ChannelSecurityFromFlags();
  if (absl::Status s = service_options.security.Validate(); !s.ok()) {
    std::cerr << "predrecon-fly: " << s.message() << "\n";
    return 2;
  }
  std::unique_ptr<predrecon::sim::Renderer> oracle_world;
  std::unique_ptr<predrecon::eval::OraclePredictor> oracle;
  if (service_options.spm_address == "oracle") {
    service_options.spm_address.clear();
    auto world = predrecon::sim::Renderer::Create(*scene);
    if (!world.ok()) return Fail(world.status());
    predrecon::sim::SurfaceSamplingOptions sampling;
    sampling.count = 16384;
    sampling.seed = 7;
    auto truth = predrecon::sim::SampleExteriorSurface(*world, scene->target, sampling);
    if (!truth.ok()) return Fail(truth.status());
    oracle = std::make_unique<predrecon::eval::OraclePredictor>(std::move(*truth));
    service_options.predictor = oracle.get();
  }
  // The embedded SPM: the inference engine over the shipped weights.
  std::unique_ptr<predrecon::spm::InferenceEngine> engine;
  const std::string weights = absl::GetFlag(FLAGS_spm_weights);
  const bool default_weights = weights == "models/spm.weights";
  const bool wants_spm = options.prior == predrecon::client::PriorSource::kPredicted;
  if (wants_spm && service_options.spm_address.empty() && service_options.predictor == nullptr && weights != "none" &&
      !(default_weights && !std::filesystem::exists(weights))) {
    predrecon::spm::InferenceEngineOptions engine_options;
    engine_options.weights_path = weights;
    engine_options.threads = absl::GetFlag(FLAGS_spm_threads);
    engine_options.max_batch = 1;  // one drone per process
    engine_options.batch_window_ms = 0.0;
    auto created = predrecon::spm::CreateInferenceEngine(engine_options);
    if (!created.ok()) return Fail(created.status());
    engine = std::move(*created);
    service_options.predictor = engine.get();
    std::cout << "[fly] embedded SPM: " << weights << "\n";
  }
  auto services = predrecon::client::MissionServices::Connect(service_options);
  if (!services.ok()) return Fail(services.status());

  auto result = predrecon::client::RunMission(*scene, options, services->get());
  if (!result.ok()) return Fail(result.status());
  std::cout << "[fly] report: " << result->report_path << "\n";
  return 0;
}
