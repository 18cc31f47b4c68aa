// predrecon-bench-missions: the planner comparison of the paper's Table I.
// Flies every method on every scene with several seeds (start sides) through
// predrecon-fly, scores each dataset with predrecon-eval-recon, and writes
// docs/mission_benchmark.md (the table, the paper's figures beside ours, every
// run) and a plot of coverage against flight time.
//
//   predrecon-bench-missions                                   everything (hours on 2 cores)
//   predrecon-bench-missions --scenes=village_house --methods=ours,exploration --seeds=1
//   predrecon-bench-missions --report_only                     tables and plot from the runs so far
//
// Resumable: a run whose report.json exists is not flown again, a run whose
// report has "reconstruction" from the same image count and scale is not
// scored again; kill it and start it again with the same flags. Runs go to OUT/<scene>/<method>/seed<k>/ (fly.log,
// recon.log beside the mission's outputs).
//
// Methods (one harness, same camera, limits and budgets):
//   ours            the SPM's prediction (models/spm.weights), coverage mode
//   plan3d          explore-then-exploit: a predefined orbit, then the coverage of its map (--prior=orbit_map)
//   capp            prior-based: the ground-truth surface as M_P, no prediction (--spm=oracle)
//   exploration     exploration only, FUEL-like: frontiers -> viewpoints -> ATSP tour (--spm_weights=none)
//   no_spm          ablation: coverage of the map's own surface, no prediction (--prior=observed_map)
//   no_local_mvs    ablation: no local MVS planning (enable_local_mvs: false)
//   no_consistency  ablation: no global consistency cost (enable_consistency_cost: false)
//   offline_optimal the yardstick: predrecon-plan-offline with full knowledge of the true mesh (same start), flown
//                   with --plan; the tables give every method's path as a multiple of it
//
// Exit status: 0 when every run flew; 1 on an error or when a run failed
// (the doc and the plot are still written, the failures listed in them and on
// stderr); 2 on bad usage.
#include <unistd.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <mutex>
#include <optional>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "absl/flags/flag.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "core/cli.h"
#include "eval/recon/plot.h"
#include "eval/recon/report_json.h"

ABSL_FLAG(std::string, scenes, "palace,village_house",
          "comma-separated scenes: built-in names, seed:N (procedural buildings) or .obj / .ply mesh paths");
ABSL_FLAG(std::string, methods, "ours,plan3d,capp,exploration,offline_optimal,no_spm,no_local_mvs,no_consistency",
          "comma-separated methods (see the file's header)");
ABSL_FLAG(int, seeds, 2, "runs per scene and method; seed k starts the drone at azimuth -90 + k * azimuth_step_deg");
ABSL_FLAG(std::string, ablation_seeds, "1",
          "runs of the ablations (no_spm, no_local_mvs, no_consistency), at most --seeds; 'all': --seeds");
ABSL_FLAG(double, azimuth_step_deg, 120, "start azimuth between seeds, degrees");
ABSL_FLAG(std::string, out, "out/bench", "folder of the runs");
ABSL_FLAG(int, jobs, 1, "missions flown at once (each uses about one core)");
ABSL_FLAG(double, max_flight_time_s, 1200, "flight-time budget of every mission, seconds");
ABSL_FLAG(double, max_path_length_m, 1500, "path-length budget of every mission, metres");
ABSL_FLAG(std::string, fly_args, "", "extra flags for every predrecon-fly run (same for all methods)");
ABSL_FLAG(bool, recon, true, "score every dataset with predrecon-eval-recon");
ABSL_FLAG(int, recon_max_images, 400,
          "images per reconstruction, evenly spaced (0: all); runs scored with another count are scored again");
ABSL_FLAG(double, recon_scale, 0.5, "image scale of the reconstruction's matching");
ABSL_FLAG(int, recon_threads, 2, "threads of each reconstruction");
ABSL_FLAG(bool, report_only, false, "fly and score nothing: tables and plot from the runs in --out");
ABSL_FLAG(std::string, doc, "docs/mission_benchmark.md", "the Markdown table to write (empty: none)");
ABSL_FLAG(std::string, note, "", "a sentence for the doc's header (e.g. which commit flew the runs)");
ABSL_FLAG(std::string, plot, "auto",
          "the coverage-against-time plot to write (auto: images/<doc's name>/coverage_vs_time.png beside --doc; "
          "empty: none)");

namespace {

namespace fs = std::filesystem;
using predrecon::recon::NumberAt;
using predrecon::recon::StringAt;

// --plot's file: "auto" puts it beside the doc (docs/x.md: docs/images/x/),
// so a benchmark written elsewhere never overwrites the committed picture.
std::string PlotPath(const std::string& flag, const std::string& doc) {
  if (flag != "auto") return flag;
  if (doc.empty()) return "";
  const fs::path d(doc);
  return (d.parent_path() / "images" / d.stem() / "coverage_vs_time.png").string();
}

struct Method {
  std::string name;
  std::string paper_name;  // the row of the paper's Table I, empty for ablations
  bool prior_model = false;
  bool ablation = false;
  std::vector<std::string> fly_flags;
  std::string what;
  std::array<int, 3> rgb;
  // Plan offline first (predrecon-plan-offline on the true mesh, same start), then fly the plan.
  bool offline_plan = false;
};

const std::vector<Method>& Methods() {
  static const std::vector<Method> kMethods = {
      {"ours", "Ours", false, false, {}, "SPM prediction (models/spm.weights), coverage mode", {214, 39, 40}},
      {"plan3d", "Plan3D", false, false, {"--prior=orbit_map"},
       "explore-then-exploit: a predefined orbit, then the coverage of its map", {31, 119, 180}},
      {"capp", "CAPP", true, false, {"--spm=oracle"}, "prior-based: the ground-truth surface as M_P", {44, 160, 44}},
      {"exploration", "FUEL", false, false, {"--spm_weights=none"},
       "exploration: frontier clusters, viewpoints, ATSP tour", {255, 127, 14}},
      {"no_spm", "", false, true, {"--prior=observed_map"}, "ours without the SPM: the map's own surface as M_P",
       {148, 103, 189}},
      {"no_local_mvs", "", false, true, {"--planner_params=enable_local_mvs: false"}, "ours without local MVS planning",
       {140, 86, 75}},
      {"no_consistency", "", false, true, {"--planner_params=enable_consistency_cost: false"},
       "ours without the global consistency cost", {127, 127, 127}},
      {"offline_optimal", "", true, false, {}, 
       "the yardstick: the offline plan with full knowledge of the true mesh (predrecon-plan-offline), flown with "
       "--plan",
       {23, 190, 207}, true},
  };
  return kMethods;
}

// The paper's Table I (path m, time s, recall %, precision %, F %).
struct PaperRow {
  double path, time, recall, precision, f;
};
std::optional<PaperRow> PaperFigure(const std::string& scene, const std::string& paper_name) {
  static const std::map<std::pair<std::string, std::string>, PaperRow> kTable = {
      {{"palace", "Plan3D"}, {375.5, 507.7, 74.48, 82.57, 78.32}},
      {{"palace", "CAPP"}, {243.6, 322.6, 69.21, 85.86, 76.64}},
      {{"palace", "FUEL"}, {371.1, 469.8, 40.31, 38.38, 39.32}},
      {{"palace", "Ours"}, {213.1, 252.7, 74.67, 86.45, 80.13}},
      {{"village_house", "Plan3D"}, {239.3, 310.6, 64.28, 72.86, 68.30}},
      {{"village_house", "CAPP"}, {193.4, 242.3, 80.30, 84.60, 82.40}},
      {{"village_house", "FUEL"}, {405.1, 506.8, 44.35, 36.46, 40.02}},
      {{"village_house", "Ours"}, {153.2, 184.6, 84.54, 83.13, 83.83}},
  };
  auto it = kTable.find({scene, paper_name});
  if (it == kTable.end()) return std::nullopt;
  return it->second;
}

std::string Quote(const std::string& s) {
  std::string out = "'";
  for (char c : s) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}

std::string BinDir() {
  std::error_code ec;
  const fs::path self = fs::read_symlink("/proc/self/exe", ec);
  return ec ? std::string("build/bin") : self.parent_path().string();
}

// A scene's folder name: a mesh's file name without its extension, "seed_N"
// for seed:N, a built-in scene's name.
std::string SceneLabel(const std::string& scene) {
  if (absl::StartsWith(scene, "seed:")) return "seed_" + scene.substr(5);
  const fs::path path(scene);
  if (path.has_extension()) return path.stem().string();
  return scene;
}

struct Run {
  std::string scene;
  const Method* method;
  int seed;
  std::string dir;
};

std::mutex g_log_mutex;
void Say(const std::string& line) {
  std::lock_guard<std::mutex> lock(g_log_mutex);
  std::cout << "[bench] " << line << std::endl;
}

int Shell(const std::string& command) {
  const int rc = std::system(command.c_str());
  return WIFEXITED(rc) ? WEXITSTATUS(rc) : 128;
}

// Flies and scores one run; returns an error note ("" when fine).
std::string Execute(const Run& run, const std::string& bin) {
  std::error_code ec;
  fs::create_directories(run.dir, ec);
  const std::string report = run.dir + "/report.json";
  std::string note;
  if (!fs::exists(report)) {
    const double azimuth = -90.0 + run.seed * absl::GetFlag(FLAGS_azimuth_step_deg);
    std::vector<std::string> args = {
        bin + "/predrecon-fly",
        "--scene=" + run.scene,
        "--out=" + run.dir,
        "--method=" + run.method->name,
        absl::StrFormat("--start_azimuth_deg=%g", azimuth),
        absl::StrFormat("--max_flight_time_s=%g", absl::GetFlag(FLAGS_max_flight_time_s)),
        absl::StrFormat("--max_path_length_m=%g", absl::GetFlag(FLAGS_max_path_length_m)),
        "--progress_period_s=60",
        "--prediction_every=10",
    };
    for (const std::string& f : run.method->fly_flags) args.push_back(f);
    if (run.method->offline_plan) {
      const std::string plan_dir = run.dir + "/plan";
      if (!fs::exists(plan_dir + "/plan.textproto")) {
        const std::string plan_command = absl::StrCat(
            Quote(bin + "/predrecon-plan-offline"), " --scene=", Quote(run.scene), " --out=", Quote(plan_dir),
            absl::StrFormat(" --start_azimuth_deg=%g", azimuth), " > ", Quote(run.dir + "/plan.log"), " 2>&1");
        Say(absl::StrCat("plan  ", run.scene, " ", run.method->name, " seed ", run.seed));
        if (const int rc = Shell(plan_command); rc != 0) {
          return absl::StrFormat("predrecon-plan-offline exited %d (see %s/plan.log)", rc, run.dir);
        }
      }
      args.push_back("--plan=" + plan_dir + "/plan.textproto");
    }
    std::string command;
    for (const std::string& a : args) absl::StrAppend(&command, Quote(a), " ");
    absl::StrAppend(&command, absl::GetFlag(FLAGS_fly_args), " > ", Quote(run.dir + "/fly.log"), " 2>&1");
    Say(absl::StrCat("fly   ", run.scene, " ", run.method->name, " seed ", run.seed));
    const auto t0 = std::chrono::steady_clock::now();
    const int rc = Shell("OMP_WAIT_POLICY=PASSIVE " + command);
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (rc != 0 || !fs::exists(report)) return absl::StrFormat("predrecon-fly exited %d (see %s/fly.log)", rc, run.dir);
    Say(absl::StrFormat("flown %s %s seed %d in %.0f s", run.scene, run.method->name, run.seed, s));
  }
  if (absl::GetFlag(FLAGS_recon)) {
    auto object = predrecon::recon::ReadJsonObject(report);
    if (!object.ok()) return std::string(object.status().message());
    // Scored already, with as many images as asked for? (Else score again: a
    // run scored with other settings is replaced.)
    const int max_images = absl::GetFlag(FLAGS_recon_max_images);
    const double in_dataset = NumberAt(*object, "images", 0);
    const double wanted = max_images > 0 ? std::min<double>(max_images, in_dataset) : in_dataset;
    const bool scored = NumberAt(*object, "reconstruction.f_score", -1) >= 0 &&
                        NumberAt(*object, "reconstruction.images", -1) == wanted &&
                        NumberAt(*object, "reconstruction.scale", -1) == absl::GetFlag(FLAGS_recon_scale);
    if (!scored) {
      const std::string command = absl::StrCat(
          Quote(bin + "/predrecon-eval-recon"), " --dataset=", Quote(run.dir), " --scene=", Quote(run.scene),
          " --out=", Quote(run.dir + "/recon"), " --report=", Quote(report),
          absl::StrFormat(" --max_images=%d --scale=%g --threads=%d", absl::GetFlag(FLAGS_recon_max_images),
                          absl::GetFlag(FLAGS_recon_scale), absl::GetFlag(FLAGS_recon_threads)),
          " > ", Quote(run.dir + "/recon.log"), " 2>&1");
      Say(absl::StrCat("score ", run.scene, " ", run.method->name, " seed ", run.seed));
      const int rc = Shell(command);
      if (rc != 0) note = absl::StrFormat("predrecon-eval-recon exited %d (see %s/recon.log)", rc, run.dir);
    }
  }
  return note;
}

struct Stats {
  std::vector<double> values;
  void Add(double v) {
    if (std::isfinite(v)) values.push_back(v);
  }
  double Sum() const {
    double s = 0;
    for (double v : values) s += v;
    return s;
  }
  double Mean() const { return values.empty() ? NAN : Sum() / values.size(); }
  double Min() const { return values.empty() ? NAN : *std::min_element(values.begin(), values.end()); }
  double Max() const { return values.empty() ? NAN : *std::max_element(values.begin(), values.end()); }
};

std::string Fmt(double v, const char* f = "%.1f") { return std::isfinite(v) ? absl::StrFormat(f, v) : "–"; }
std::string Range(const Stats& s, double scale = 1.0, const char* f = "%.1f") {
  if (s.values.empty()) return "–";
  std::string out = Fmt(scale * s.Mean(), f);
  if (s.values.size() > 1) absl::StrAppend(&out, " <sub>", Fmt(scale * s.Min(), f), "–", Fmt(scale * s.Max(), f), "</sub>");
  return out;
}

struct Aggregate {
  Stats path, time, coverage, recall, precision, f, collisions, wall, after_last_gain;
  int runs = 0, completed = 0, scored = 0;
  // Per run: coverage against mission time and path (coverage_timeline.csv).
  std::vector<std::vector<std::array<double, 3>>> timelines;
};

// Mean over the runs of the first time and path at which coverage reached
// `level`; NAN when a run never did.
std::pair<double, double> TimeAndPathTo(const Aggregate& a, double level) {
  Stats t, p;
  for (const auto& rows : a.timelines) {
    bool reached = false;
    for (const auto& r : rows) {
      if (r[2] >= level) {
        t.Add(r[0]);
        p.Add(r[1]);
        reached = true;
        break;
      }
    }
    if (!reached) return {NAN, NAN};
  }
  return {t.Mean(), p.Mean()};
}

std::vector<std::array<double, 3>> ReadTimeline(const std::string& path) {
  std::vector<std::array<double, 3>> rows;
  std::ifstream in(path);
  std::string line;
  std::getline(in, line);  // header
  while (std::getline(in, line)) {
    std::vector<std::string> f = absl::StrSplit(line, ',');
    if (f.size() < 3) continue;
    rows.push_back({std::atof(f[0].c_str()), std::atof(f[1].c_str()), std::atof(f[2].c_str())});
  }
  return rows;
}

// Flight time after the last coverage gain: from the first timeline row
// within 0.2 points of the final coverage to the end of the flight (issue 12:
// at most 30 s). NAN without a timeline.
constexpr double kLastGainSlack = 0.002;
double FlightAfterLastGain(const std::vector<std::array<double, 3>>& rows) {
  if (rows.empty()) return NAN;
  const double final_coverage = rows.back()[2];
  for (const auto& r : rows) {
    if (r[2] >= final_coverage - kLastGainSlack) return rows.back()[0] - r[0];
  }
  return 0.0;
}

// "no progress for 180 s: ..." -> "no progress for 180 s".
std::string ShortReason(const std::string& reason) {
  std::string s = reason.substr(0, std::min(reason.find(':'), reason.find('(')));
  while (!s.empty() && s.back() == ' ') s.pop_back();
  return s.size() > 48 ? s.substr(0, 48) : s;
}

std::string Today() {
  std::time_t t = std::time(nullptr);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%d", std::gmtime(&t));
  return buf;
}

int Fail(const std::string& message) {
  std::cerr << "predrecon-bench-missions: " << message << "\n";
  return 1;
}

}  // namespace

int main(int argc, char** argv) {
  predrecon::ParseCommandLine(argc, argv,
                              "Flies every method on every scene (several seeds), scores the reconstructions and "
                              "writes the Table I comparison.\n"
                              "Usage: predrecon-bench-missions [--scenes=a,b] [--methods=a,b] [--seeds=N] [--jobs=N]",
                              "tools/bench_missions_main.cc");
  const std::vector<std::string> scenes = absl::StrSplit(absl::GetFlag(FLAGS_scenes), ',', absl::SkipEmpty());
  std::vector<const Method*> methods;
  for (absl::string_view name : absl::StrSplit(absl::GetFlag(FLAGS_methods), ',', absl::SkipEmpty())) {
    auto it = std::find_if(Methods().begin(), Methods().end(), [&](const Method& m) { return m.name == name; });
    if (it == Methods().end()) {
      std::cerr << "predrecon-bench-missions: --methods: unknown method '" << name << "'\n";
      return 2;
    }
    methods.push_back(&*it);
  }
  const int seeds = absl::GetFlag(FLAGS_seeds);
  const std::string ablation_flag = absl::GetFlag(FLAGS_ablation_seeds);
  const int ablation_seeds = ablation_flag == "all" ? seeds : std::min(seeds, std::atoi(ablation_flag.c_str()));
  if (scenes.empty() || methods.empty() || seeds < 1 || seeds > 12 || ablation_seeds < 0 ||
      absl::GetFlag(FLAGS_jobs) < 1) {
    std::cerr << "predrecon-bench-missions: need scenes, methods, --seeds in [1, 12], --ablation_seeds >= 0 and "
                 "--jobs >= 1\n";
    return 2;
  }
  const std::string out = absl::GetFlag(FLAGS_out);
  const std::string bin = BinDir();
  if (!absl::GetFlag(FLAGS_report_only) && !fs::exists(bin + "/predrecon-fly")) {
    return Fail(absl::StrCat("no predrecon-fly beside this tool in ", bin, " (build it: make build)"));
  }

  // Seed by seed, the compared methods before the ablations: a benchmark cut
  // short has whole rows of the table.
  std::vector<Run> runs;
  for (bool ablations : {false, true})
    for (int k = 0; k < seeds; ++k)
      for (const std::string& scene : scenes)
        for (const Method* m : methods)
          if (m->ablation == ablations && k < (m->ablation ? ablation_seeds : seeds))
            runs.push_back({scene, m, k, absl::StrFormat("%s/%s/%s/seed%d", out, SceneLabel(scene), m->name, k)});

  std::map<std::string, std::string> failures;
  if (!absl::GetFlag(FLAGS_report_only)) {
    std::atomic<std::size_t> next{0};
    std::atomic<int> done{0};
    std::mutex failures_mutex;
    const auto t0 = std::chrono::steady_clock::now();
    auto worker = [&] {
      for (std::size_t i; (i = next++) < runs.size();) {
        const std::string note = Execute(runs[i], bin);
        if (!note.empty()) {
          std::lock_guard<std::mutex> lock(failures_mutex);
          failures[runs[i].dir] = note;
          {
            std::lock_guard<std::mutex> log_lock(g_log_mutex);
            std::cerr << "[bench] FAILED " << runs[i].dir << ": " << note << std::endl;
          }
        }
        const int d = ++done;
        const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        Say(absl::StrFormat("%d / %d runs done, %.0f min so far", d, static_cast<int>(runs.size()), s / 60));
      }
    };
    std::vector<std::thread> pool;
    for (int j = 0; j < absl::GetFlag(FLAGS_jobs); ++j) pool.emplace_back(worker);
    for (auto& t : pool) t.join();
  }

  // --- Aggregate ---------------------------------------------------------------
  std::map<std::pair<std::string, std::string>, Aggregate> table;
  std::vector<predrecon::recon::PlotPanel> panels;
  std::string per_run =
      "| scene | method | seed | start azimuth (deg) | path (m) | time (s) | coverage (%) | recall (%) | precision (%) | "
      "F-score (%) | images | collisions | stop | after last gain (s) | wall (s) |\n"
      "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n";
  std::string machine;
  for (const std::string& scene : scenes) {
    predrecon::recon::PlotPanel panel;
    panel.title = absl::StrCat(scene, ": coverage against flight time");
    for (const Method* m : methods) {
      Aggregate& a = table[{scene, m->name}];
      for (const Run& run : runs) {
        if (run.scene != scene || run.method != m) continue;
        auto report = predrecon::recon::ReadJsonObject(run.dir + "/report.json");
        if (!report.ok()) continue;
        const auto& r = *report;
        ++a.runs;
        a.completed += NumberAt(r, "completed", 0) > 0 ? 1 : 0;
        a.path.Add(NumberAt(r, "path_length_m", NAN));
        a.time.Add(NumberAt(r, "flight_time_s", NAN));
        a.coverage.Add(100 * NumberAt(r, "coverage", NAN));
        a.collisions.Add(NumberAt(r, "collisions", NAN));
        a.wall.Add(NumberAt(r, "wall_time_s", NAN));
        const double f = NumberAt(r, "reconstruction.f_score", NAN);
        if (std::isfinite(f)) {
          ++a.scored;
          a.recall.Add(100 * NumberAt(r, "reconstruction.recall", NAN));
          a.precision.Add(100 * NumberAt(r, "reconstruction.precision", NAN));
          a.f.Add(100 * f);
        }
        if (machine.empty()) {
          machine = absl::StrFormat("%d hardware threads, load %s at the start of the first run",
                                    static_cast<int>(NumberAt(r, "machine.hardware_threads", 0)),
                                    StringAt(r, "machine.loadavg_start", "?"));
        }
        const std::vector<std::array<double, 3>> timeline = ReadTimeline(run.dir + "/coverage_timeline.csv");
        const double after_gain = FlightAfterLastGain(timeline);
        a.after_last_gain.Add(after_gain);
        absl::StrAppend(&per_run,
                        absl::StrFormat("| %s | %s | %d | %.0f | %.1f | %.1f | %.1f | %s | %s | %s | %d | %d | %s | %s | %.0f |\n",
                                        scene, m->name, run.seed, NumberAt(r, "start_azimuth_deg", NAN),
                                        NumberAt(r, "path_length_m", NAN), NumberAt(r, "flight_time_s", NAN),
                                        100 * NumberAt(r, "coverage", NAN), Fmt(100 * NumberAt(r, "reconstruction.recall", NAN)),
                                        Fmt(100 * NumberAt(r, "reconstruction.precision", NAN)), Fmt(100 * f),
                                        static_cast<int>(NumberAt(r, "images", 0)),
                                        static_cast<int>(NumberAt(r, "collisions", 0)),
                                        NumberAt(r, "completed", 0) > 0 ? "complete" : ShortReason(StringAt(r, "stop_reason", "?")),
                                        Fmt(after_gain, "%.0f"), NumberAt(r, "wall_time_s", NAN)));
        predrecon::recon::PlotSeries series;
        series.label = m->name;
        series.rgb = m->rgb;
        series.dashed = m->ablation;
        a.timelines.push_back(timeline);
        for (const auto& row : a.timelines.back()) {
          series.x.push_back(row[0]);
          series.y.push_back(100 * row[2]);
        }
        if (!series.x.empty()) panel.series.push_back(std::move(series));
      }
    }
    panels.push_back(std::move(panel));
  }

  std::string doc = absl::StrCat(
      "# Mission benchmark: the paper's Table I\n\n"
      "Written by `predrecon-bench-missions` (tools/bench_missions_main.cc) on ", Today(),
      "; do not edit by hand, run it again. Every figure below is the mean over the runs (smallest–largest "
      "beneath when there are several); the paper's figures are from its Table I (AirSim, its own scenes; ours "
      "are this project's simulator and scenes, so compare ratios rather than metres).\n\n"
      "Harness: predrecon-fly, same camera, limits and budgets for every method: ",
      absl::StrFormat("flight-time budget %.0f s, path budget %.0f m, the no-progress rule (180 s)",
                      absl::GetFlag(FLAGS_max_flight_time_s), absl::GetFlag(FLAGS_max_path_length_m)),
      absl::GetFlag(FLAGS_fly_args).empty() ? "" : absl::StrCat(", extra flags `", absl::GetFlag(FLAGS_fly_args), "`"),
      ". Seed k starts the drone at azimuth -90 + ", absl::GetFlag(FLAGS_azimuth_step_deg),
      " k degrees round the building. Coverage: ground-truth surface samples seen by >= 2 images at a usable "
      "triangulation angle (docs/mission.md). Recall, precision and F-score: predrecon-eval-recon (CPU MVS, 0.05 m "
      "resampling, 0.1 m threshold) over ",
      absl::StrFormat("at most %d evenly spaced images at scale %g", absl::GetFlag(FLAGS_recon_max_images),
                      absl::GetFlag(FLAGS_recon_scale)),
      " (docs/reconstruction.md). Machine: ", machine.empty() ? "unknown" : machine,
      "; missions flown ", absl::GetFlag(FLAGS_jobs), " at a time.",
      absl::GetFlag(FLAGS_note).empty() ? "" : absl::StrCat(" ", absl::GetFlag(FLAGS_note)), "\n\n");
  absl::StrAppend(&doc, "Methods:\n\n");
  for (const Method* m : methods) {
    absl::StrAppend(&doc, "- `", m->name, "`", m->paper_name.empty() ? "" : absl::StrCat(" (paper: ", m->paper_name, ")"),
                    ": ", m->what, m->fly_flags.empty() ? "" : absl::StrCat(" — `", absl::StrJoin(m->fly_flags, " "), "`"),
                    "\n");
  }
  // Many buildings (e.g. 20 procedural ones): one row each, ours beside every
  // other compared method, and how often ours meets the flight goals.
  if (scenes.size() >= 3 && std::count_if(methods.begin(), methods.end(), [](const Method* m) { return m->name == "ours"; })) {
    std::vector<const Method*> others;
    for (const Method* m : methods) {
      if (m->name != "ours" && !m->ablation) others.push_back(m);
    }
    absl::StrAppend(&doc, "\n## Every building at a glance\n\nMeans over the runs; *end*: runs that ended COMPLETE "
                          "(the planner said nothing is left that can be seen or reached) of all runs.\n\n"
                          "| building | ours path (m) | ours coverage (%) | ours end | ours after last gain (s) | ours "
                          "collisions |");
    for (const Method* m : others) {
      absl::StrAppend(&doc, " ", m->name, " path (m) | ", m->name, " coverage (%) | ours / ", m->name, " path |");
    }
    absl::StrAppend(&doc, "\n|---|---|---|---|---|---|");
    for (std::size_t k = 0; k < others.size(); ++k) absl::StrAppend(&doc, "---|---|---|");
    absl::StrAppend(&doc, "\n");
    int flown = 0, covered = 0, complete = 0, collisions = 0, prompt = 0;
    std::map<std::string, int> better, compared;
    for (const std::string& scene : scenes) {
      const Aggregate& o = table[{scene, "ours"}];
      if (o.runs == 0) continue;
      ++flown;
      covered += o.coverage.Mean() >= 95.0 ? 1 : 0;
      complete += o.completed == o.runs ? 1 : 0;
      collisions += static_cast<int>(o.collisions.Sum());
      const double worst_tail = o.after_last_gain.Max();
      prompt += worst_tail <= 30.0 ? 1 : 0;  // false for NAN (no timeline)
      absl::StrAppend(&doc, absl::StrFormat("| %s | %.1f | %.1f | %d / %d | %s | %.0f |", scene, o.path.Mean(),
                                            o.coverage.Mean(), o.completed, o.runs, Fmt(worst_tail, "%.0f"),
                                            o.collisions.Sum()));
      for (const Method* m : others) {
        const Aggregate& a = table[{scene, m->name}];
        if (a.runs == 0) {
          absl::StrAppend(&doc, " – | – | – |");
          continue;
        }
        ++compared[m->name];
        // Shorter at equal or higher coverage (0.5 points of slack: the coverage's own resolution).
        const bool wins = o.path.Mean() < a.path.Mean() && o.coverage.Mean() >= a.coverage.Mean() - 0.5;
        better[m->name] += wins ? 1 : 0;
        absl::StrAppend(&doc, absl::StrFormat(" %.1f | %.1f | %.2f×%s |", a.path.Mean(), a.coverage.Mean(),
                                              o.path.Mean() / a.path.Mean(), wins ? " ✓" : ""));
      }
      absl::StrAppend(&doc, "\n");
    }
    absl::StrAppend(&doc, absl::StrFormat("\nOurs on %d buildings: coverage ≥ 95 %% on %d (goal: 18 of 20), every run "
                                          "COMPLETE on %d, ended within 30 s of the last coverage gain (0.2 points) on "
                                          "%d, %d collisions (goal: 0).",
                                          flown, covered, complete, prompt, collisions));
    for (const Method* m : others) {
      absl::StrAppend(&doc, absl::StrFormat(" Shorter than %s at equal or higher coverage (✓) on %d of %d.", m->name,
                                            better[m->name], compared[m->name]));
    }
    absl::StrAppend(&doc, "\n");
  }
  for (const std::string& scene : scenes) {
    absl::StrAppend(&doc, "\n## ", scene, "\n\n",
                    "| method | prior model | path (m) | path / offline_optimal | time (s) | coverage (%) | recall (%) | "
                    "precision (%) | F-score (%) | collisions (all runs) | runs | paper path (m) | paper time (s) | "
                    "paper R / P / F (%) |\n"
                    "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
    // The yardstick: every method's mean path as a multiple of the offline plan's.
    const auto yardstick = table.find({scene, "offline_optimal"});
    const double optimal_path =
        yardstick != table.end() && yardstick->second.runs > 0 ? yardstick->second.path.Mean() : 0.0;
    for (const Method* m : methods) {
      const Aggregate& a = table[{scene, m->name}];
      const auto paper = PaperFigure(scene, m->paper_name);
      absl::StrAppend(&doc, absl::StrFormat(
                                "| %s | %s | %s | %s | %s | %s | %s | %s | %s | %s | %d | %s | %s | %s |\n", m->name,
                                m->prior_model ? "yes" : "no", Range(a.path),
                                optimal_path > 0 && a.runs > 0 ? Fmt(a.path.Mean() / optimal_path, "%.2f×") : "–",
                                Range(a.time), Range(a.coverage),
                                Range(a.recall), Range(a.precision), Range(a.f),
                                Fmt(a.collisions.Sum(), "%.0f"), a.runs,
                                paper ? Fmt(paper->path) : "", paper ? Fmt(paper->time) : "",
                                paper ? absl::StrFormat("%.2f / %.2f / %.2f", paper->recall, paper->precision, paper->f)
                                      : ""));
    }
    // The goal's ratios.
    const Aggregate& ours = table[{scene, "ours"}];
    auto ratio = [&](const std::string& other, bool path) {
      auto it = table.find({scene, other});
      if (it == table.end() || ours.runs == 0 || it->second.runs == 0) return std::string("–");
      const double a = path ? ours.path.Mean() : ours.time.Mean();
      const double b = path ? it->second.path.Mean() : it->second.time.Mean();
      return Fmt(a / b, "%.2f");
    };
    auto paper_ratio = [&](const std::string& other) {
      const auto a = PaperFigure(scene, "Ours"), b = PaperFigure(scene, other);
      return a && b ? absl::StrFormat("%.2f / %.2f", a->path / b->path, a->time / b->time) : std::string("–");
    };
    absl::StrAppend(&doc, "\nOurs against exploration: path ", ratio("exploration", true), "×, time ",
                    ratio("exploration", false), "× (goal ≤ 0.55×; the paper ", paper_ratio("FUEL"),
                    "). Against the prior-based planner: path ", ratio("capp", true), "×, time ", ratio("capp", false),
                    "× (goal ≤ 1.0×; the paper ", paper_ratio("CAPP"), ").\n");
    // At equal coverage: the highest 5 % step every compared method reached.
    double level = 1.0;
    for (const Method* m : methods) {
      const Aggregate& a = table[{scene, m->name}];
      if (m->ablation || a.runs == 0) continue;
      double lowest = 1.0;
      for (double c : a.coverage.values) lowest = std::min(lowest, c / 100.0);
      level = std::min(level, std::floor(lowest * 20.0) / 20.0);
    }
    if (level > 0 && level < 1) {
      absl::StrAppend(&doc, absl::StrFormat("\nTo %.0f %% coverage (the highest level every run of the compared methods "
                                            "reached), mean time / path:", 100 * level));
      for (const Method* m : methods) {
        const auto [t, p] = TimeAndPathTo(table[{scene, m->name}], level);
        if (std::isfinite(t)) absl::StrAppend(&doc, absl::StrFormat(" %s %.0f s / %.0f m;", m->name, t, p));
      }
      const auto ours_to = TimeAndPathTo(table[{scene, "ours"}], level);
      const auto expl_to = TimeAndPathTo(table[{scene, "exploration"}], level);
      if (std::isfinite(ours_to.first) && std::isfinite(expl_to.first)) {
        absl::StrAppend(&doc, absl::StrFormat(" ours against exploration %.2f× the time, %.2f× the path.",
                                              ours_to.first / expl_to.first, ours_to.second / expl_to.second));
      }
      absl::StrAppend(&doc, "\n");
    }
  }
  const std::string plot_path = PlotPath(absl::GetFlag(FLAGS_plot), absl::GetFlag(FLAGS_doc));
  if (!plot_path.empty()) {
    absl::StrAppend(&doc, "\n## Coverage against flight time\n\nSolid: the compared methods; dashed: the ablations; one "
                          "line per run.\n\n![coverage against flight time](",
                    fs::relative(plot_path, fs::path(absl::GetFlag(FLAGS_doc)).parent_path()).string(),
                    ")\n");
  }
  absl::StrAppend(&doc, "\n## Every run\n\n", per_run);
  if (!failures.empty()) {
    absl::StrAppend(&doc, "\n## Failed runs\n\n");
    for (const auto& [dir, note] : failures) absl::StrAppend(&doc, "- ", dir, ": ", note, "\n");
  }

  if (!plot_path.empty()) {
    std::error_code ec;
    fs::create_directories(fs::path(plot_path).parent_path(), ec);
    predrecon::recon::PlotOptions options;
    options.x_label = "flight time (s)";
    options.y_label = "coverage (%)";
    options.y_min = 0;
    options.y_max = 100;
    if (absl::Status s = predrecon::recon::WriteLinePlot(plot_path, panels, options); !s.ok()) return Fail(std::string(s.message()));
    Say("wrote " + plot_path);
  }
  if (const std::string path = absl::GetFlag(FLAGS_doc); !path.empty()) {
    std::ofstream file(path);
    file << doc;
    if (!file) return Fail("cannot write " + path);
    Say("wrote " + path);
  }
  if (!failures.empty()) {
    std::cerr << "[bench] " << failures.size() << " of " << runs.size() << " runs failed (listed in the doc)" << std::endl;
    return 1;
  }
  return 0;
}
