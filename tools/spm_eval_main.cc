// predrecon-eval-spm: the SPM against the PCN baseline and two geometric
// baselines (mirror symmetry, bounding-box extrapolation) on the held-out
// split of predrecon-spm-data shards (issue 4), and pictures of partial
// inputs, predictions and ground truth.
//
// Every method completes the same partial cloud M_C into M_P (the input
// followed by what the method adds); M_P and the ground truth are each
// subsampled to --eval_points and compared in the ground truth's normalised
// frame (p - C_C) / (2 s_gt), C_C the input's centroid and s_gt the largest
// per-axis half-extent of the ground truth about it: the building spans
// about one unit, so F-score@1% is at 0.01 (as predrecon-train-spm
// validates). CD-L1 is (mean_a d + mean_b d) / 2 (x1e-3), CD-L2 Eq. 3's
// squared form (x1e-4). Latency: the method's wall time per cloud on
// --threads LibTorch threads (median).
//
//   predrecon-eval-spm --data=data/spm --spm_weights=models/spm.weights --pcn_weights=models/pcn.weights
//                      [--markdown=docs/spm_eval.md] [--pictures=out/spm_pictures
//                       --picture_data=data/spm_palace,data/spm_village_house]
//
// Exit status: 0 on success, 1 on an error, 2 on bad usage.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <random>
#include <string>
#include <vector>

#include <torch/torch.h>

#include "absl/flags/flag.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_split.h"
#include "core/cli.h"
#include "core/point_cloud_io.h"
#include "sim/renderer.h"
#include "spm_service/baselines.h"
#include "spm_service/completion_metrics.h"
#include "spm_service/dataset.h"
#include "spm_service/internal/training.h"
#include "spm_service/network.h"

ABSL_FLAG(std::string, data, "", "folder of shard_*.bin files (predrecon-spm-data --out)");
ABSL_FLAG(std::string, split, "test", "split to evaluate: test, val or train");
ABSL_FLAG(std::string, spm_weights, "", "SPM weights (empty: the SPM row is left out)");
ABSL_FLAG(std::string, pcn_weights, "", "PCN weights (empty: the PCN row is left out)");
ABSL_FLAG(std::string, more_weights, "",
          "further networks as comma-separated LABEL=PATH (e.g. an earlier checkpoint), each a row");
ABSL_FLAG(double, confidence_threshold, 0.5,
          "networks with a confidence head get a second row: their predicted points at least this confident (0: none)");
ABSL_FLAG(int, max_pairs, 0, "evaluate at most this many pairs (0: all)");
ABSL_FLAG(int, input_points, 8192, "N_C: network inputs are resampled to this many points");
ABSL_FLAG(int, eval_points, 8192, "M_P and the ground truth are subsampled to this many points for the metrics");
ABSL_FLAG(int, threads, 1, "LibTorch threads");
ABSL_FLAG(uint64_t, seed, 1, "seed of resampling and subsampling");
ABSL_FLAG(double, unseen_distance_m, 0.2,
          "the unseen part: ground truth (and completed points) farther than this from every input point");
ABSL_FLAG(std::string, markdown, "", "write the table as markdown to this file");
ABSL_FLAG(std::string, pictures, "", "folder for PNG pictures (input | methods | ground truth per view)");
ABSL_FLAG(std::string, picture_data, "", "comma-separated shard folders to draw (e.g. predrecon-spm-data --scene=palace)");

namespace {

namespace spm = predrecon::spm;
namespace internal = predrecon::spm::internal;
using predrecon::PointCloud3f;

struct Method {
  std::string name;
  std::function<PointCloud3f(const PointCloud3f&)> complete;
  uint64_t parameters = 0;
};

struct Score {
  double cd_l1 = 0, cd_l2 = 0, f_score = 0;
  // The unseen part (spm::ScoreUnseenPart at the F-score's threshold), summed
  // over the pairs that have one (`unseen_pairs`), and the scale error.
  double unseen_recall = 0, unseen_precision = 0, unseen_f = 0, scale_error = 0;
  int unseen_pairs = 0;
};

torch::Tensor ToTensor(const std::vector<Eigen::Vector3f>& points, const Eigen::Vector3f& centre, float scale) {
  torch::Tensor t = torch::empty({1, static_cast<int64_t>(points.size()), 3});
  float* d = t.data_ptr<float>();
  for (std::size_t i = 0; i < points.size(); ++i)
    for (int k = 0; k < 3; ++k) d[3 * i + k] = (points[i][k] - centre[k]) / scale;
  return t;
}

std::vector<Eigen::Vector3f> Subsample(const std::vector<Eigen::Vector3f>& points, int n, std::mt19937_64& rng) {
  std::vector<Eigen::Vector3f> out(points);
  if (static_cast<int>(out.size()) > n) {
    std::shuffle(out.begin(), out.end(), rng);
    out.resize(n);
  }
  return out;
}

Score Compare(const std::vector<Eigen::Vector3f>& completed, const std::vector<Eigen::Vector3f>& truth,
              const Eigen::Vector3f& centre, float scale) {
  const internal::ChamferTerms t = internal::Chamfer(ToTensor(completed, centre, scale), ToTensor(truth, centre, scale));
  Score s;
  s.cd_l1 = internal::ChamferL1(t).item<double>();
  s.cd_l2 = internal::ChamferL2(t).item<double>();
  const double th = 0.01 * 0.01;
  const double precision = (t.a_to_b_sq < th).to(torch::kFloat).mean().item<double>();
  const double recall = (t.b_to_a_sq < th).to(torch::kFloat).mean().item<double>();
  s.f_score = precision + recall > 0 ? 2 * precision * recall / (precision + recall) : 0.0;
  return s;
}

// The normalisation of a pair: input centroid, 2 x the largest half-extent of the truth about it.
std::pair<Eigen::Vector3f, float> Frame(const std::vector<Eigen::Vector3f>& input,
                                        const std::vector<Eigen::Vector3f>& truth) {
  Eigen::Vector3f c = Eigen::Vector3f::Zero();
  for (const Eigen::Vector3f& p : input) c += p;
  c /= std::max<std::size_t>(input.size(), 1);
  float s = 0;
  for (const Eigen::Vector3f& p : truth) s = std::max(s, (p - c).cwiseAbs().maxCoeff());
  return {c, std::max(2.0f * s, 1e-3f)};
}

// A learned method: the input resampled to N_C, the fine prediction N_C
// points; with min_confidence > 0, only the predicted points the network's
// confidence head gives at least that (the input is kept whole).
Method Learned(const std::string& name, std::shared_ptr<spm::Network> net, double min_confidence = 0.0) {
  Method m;
  m.name = name;
  m.parameters = net->ParameterCount();
  m.complete = [net, min_confidence](const PointCloud3f& input) {
    const int n = absl::GetFlag(FLAGS_input_points);
    PointCloud3f fed;
    if (static_cast<int>(input.size()) >= n) {
      fed = predrecon::Downsample(input, n, absl::GetFlag(FLAGS_seed));
    } else {
      std::mt19937_64 rng(absl::GetFlag(FLAGS_seed));
      const torch::Tensor t = internal::ResamplePoints(input.points_m, n, rng);
      const float* d = t.data_ptr<float>();
      for (int i = 0; i < n; ++i) fed.points_m.emplace_back(d[3 * i], d[3 * i + 1], d[3 * i + 2]);
    }
    auto result = net->Predict({&fed}, n);
    if (!result.ok()) {
      std::fprintf(stderr, "predrecon-eval-spm: %s\n", result.status().ToString().c_str());
      std::exit(1);
    }
    PointCloud3f surface = spm::PredictedSurface(input, result->front());
    if (min_confidence <= 0.0 || surface.confidence.size() != surface.size()) return surface;
    PointCloud3f kept;
    for (std::size_t i = 0; i < surface.size(); ++i) {
      if (surface.confidence[i] >= min_confidence) kept.points_m.push_back(surface.points_m[i]);
    }
    return kept;
  };
  return m;
}

// --- Pictures: point splats, oblique orthographic view, coloured by height. ---

void Colormap(double t, uint8_t* rgb) {
  // Blue -> teal -> yellow (viridis-like anchors).
  static const double anchors[5][3] = {{68, 1, 84}, {59, 82, 139}, {33, 145, 140}, {94, 201, 98}, {253, 231, 37}};
  t = std::clamp(t, 0.0, 1.0) * 4.0;
  const int i = std::min(3, static_cast<int>(t));
  const double f = t - i;
  for (int k = 0; k < 3; ++k) rgb[k] = static_cast<uint8_t>(anchors[i][k] * (1 - f) + anchors[i + 1][k] * f);
}

// Draws `points` into panel `panel` of `image` (square panels side by side).
void DrawPanel(const std::vector<Eigen::Vector3f>& points, const Eigen::Vector3f& lo, const Eigen::Vector3f& hi,
               int panel, int size, predrecon::sim::ColorImage* image) {
  const double az = -0.75 * M_PI, el = 0.5;  // looking from the south-west, 29 degrees down
  const Eigen::Vector3d view(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), -std::sin(el));
  const Eigen::Vector3d right = Eigen::Vector3d::UnitZ().cross(-view).normalized();
  const Eigen::Vector3d up = (-view).cross(right).normalized();
  const Eigen::Vector3d centre = 0.5 * (lo + hi).cast<double>();
  const double extent = 0.62 * (hi - lo).cast<double>().norm();
  std::vector<float> depth(static_cast<std::size_t>(size) * size, 1e30f);
  for (const Eigen::Vector3f& pf : points) {
    const Eigen::Vector3d p = pf.cast<double>() - centre;
    const int u = static_cast<int>((0.5 + p.dot(right) / (2 * extent)) * size);
    const int v = static_cast<int>((0.5 - p.dot(up) / (2 * extent)) * size);
    const float z = static_cast<float>(p.dot(view));
    uint8_t rgb[3];
    Colormap((pf.z() - lo.z()) / std::max(1e-3f, hi.z() - lo.z()), rgb);
    for (int dv = 0; dv < 2; ++dv)
      for (int du = 0; du < 2; ++du) {
        const int x = u + du, y = v + dv;
        if (x < 0 || y < 0 || x >= size || y >= size) continue;
        float& d = depth[static_cast<std::size_t>(y) * size + x];
        if (z >= d) continue;
        d = z;
        uint8_t* px = &image->rgb[(static_cast<std::size_t>(y) * image->width_px + panel * size + x) * 3];
        // Shade by depth a little so the far side reads darker.
        const double shade = std::clamp(0.75 - 0.25 * z / extent, 0.45, 1.0);
        for (int k = 0; k < 3; ++k) px[k] = static_cast<uint8_t>(rgb[k] * shade);
      }
  }
}

int DrawPictures(const std::vector<Method>& methods) {
  const std::string dir = absl::GetFlag(FLAGS_pictures);
  std::filesystem::create_directories(dir);
  const std::vector<std::string> folders = absl::StrSplit(absl::GetFlag(FLAGS_picture_data), ',', absl::SkipEmpty());
  for (const std::string& data : folders) {
    std::error_code ec;
    std::filesystem::directory_iterator files(data, ec);
    if (ec) {
      std::fprintf(stderr, "predrecon-eval-spm: --picture_data folder %s: %s\n", data.c_str(), ec.message().c_str());
      return 1;
    }
    for (const auto& entry : files) {
      if (entry.path().extension() != ".bin") continue;
      auto shard = spm::ReadShard(entry.path().string());
      if (!shard.ok()) {
        std::fprintf(stderr, "predrecon-eval-spm: %s\n", shard.status().ToString().c_str());
        return 1;
      }
      for (const spm::BuildingRecord& r : *shard) {
        for (std::size_t v = 0; v < r.views.size(); ++v) {
          PointCloud3f input;
          input.points_m = r.views[v].points_m;
          Eigen::Vector3f lo = Eigen::Vector3f::Constant(1e30f), hi = -lo;
          for (const Eigen::Vector3f& p : r.target_m) {
            lo = lo.cwiseMin(p);
            hi = hi.cwiseMax(p);
          }
          const int size = 360, panels = static_cast<int>(methods.size()) + 2;
          predrecon::sim::ColorImage image;
          image.width_px = size * panels;
          image.height_px = size;
          image.rgb.assign(static_cast<std::size_t>(image.width_px) * size * 3, 255);
          DrawPanel(input.points_m, lo, hi, 0, size, &image);
          std::string names = "input";
          for (std::size_t m = 0; m < methods.size(); ++m) {
            DrawPanel(methods[m].complete(input).points_m, lo, hi, static_cast<int>(m) + 1, size, &image);
            absl::StrAppend(&names, " | ", methods[m].name);
          }
          DrawPanel(r.target_m, lo, hi, panels - 1, size, &image);
          const std::string name = absl::StrFormat("%s/%s_view%zu.png", dir,
                                                   std::filesystem::path(data).filename().string(), v);
          const absl::Status written = predrecon::sim::WritePng(name, image);
          if (!written.ok()) {
            std::fprintf(stderr, "predrecon-eval-spm: %s\n", written.ToString().c_str());
            return 1;
          }
          std::printf("picture %s (%s | ground truth; completeness %.0f %%)\n", name.c_str(), names.c_str(),
                      100.0 * r.views[v].completeness);
        }
      }
    }
  }
  return 0;
}

double Median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

int Run() {
  const std::string data = absl::GetFlag(FLAGS_data);
  if (data.empty() && absl::GetFlag(FLAGS_picture_data).empty()) {
    std::fprintf(stderr, "predrecon-eval-spm: --data (or --picture_data with --pictures) is required\n");
    return 2;
  }
  spm::Split split;
  const std::string split_name = absl::GetFlag(FLAGS_split);
  if (split_name == "test") split = spm::Split::kTest;
  else if (split_name == "val") split = spm::Split::kVal;
  else if (split_name == "train") split = spm::Split::kTrain;
  else {
    std::fprintf(stderr, "predrecon-eval-spm: --split must be test, val or train\n");
    return 2;
  }
  torch::set_num_threads(absl::GetFlag(FLAGS_threads));
  spm::TuneAllocatorForTensors();

  std::vector<Method> methods;
  methods.push_back({"input only (no completion)", [](const PointCloud3f& in) { return in; }, 0});
  methods.push_back({"mirror symmetry", [](const PointCloud3f& in) { return spm::MirrorCompletion(in); }, 0});
  methods.push_back({"bounding box", [](const PointCloud3f& in) { return spm::BoxCompletion(in); }, 0});
  std::vector<std::pair<std::string, std::string>> networks = {{"PCN", absl::GetFlag(FLAGS_pcn_weights)},
                                                               {"SPM (ours)", absl::GetFlag(FLAGS_spm_weights)}};
  for (absl::string_view item : absl::StrSplit(absl::GetFlag(FLAGS_more_weights), ',', absl::SkipEmpty())) {
    const std::vector<std::string> parts = absl::StrSplit(item, absl::MaxSplits('=', 1));
    if (parts.size() != 2 || parts[0].empty() || parts[1].empty()) {
      std::fprintf(stderr, "predrecon-eval-spm: --more_weights item \"%s\" is not LABEL=PATH\n", std::string(item).c_str());
      return 2;
    }
    networks.emplace_back(parts[0], parts[1]);
  }
  for (const auto& [name, path] : networks) {
    if (path.empty()) continue;
    auto net = spm::Network::Load(path);
    if (!net.ok()) {
      std::fprintf(stderr, "predrecon-eval-spm: %s: %s\n", path.c_str(), net.status().ToString().c_str());
      return 1;
    }
    std::shared_ptr<spm::Network> shared(std::move(*net));
    methods.push_back(Learned(name, shared));
    const double threshold = absl::GetFlag(FLAGS_confidence_threshold);
    if (shared->options().confidence_hidden > 0 && threshold > 0.0) {
      methods.push_back(Learned(absl::StrCat(name, ", confidence >= ", threshold), shared, threshold));
    }
  }

  if (!absl::GetFlag(FLAGS_pictures).empty() && !absl::GetFlag(FLAGS_picture_data).empty()) {
    std::vector<Method> drawn;
    for (const Method& m : methods)
      if (m.name != "input only (no completion)") drawn.push_back(m);
    if (const int rc = DrawPictures(drawn); rc != 0) return rc;
  }
  if (data.empty()) return 0;

  std::vector<std::string> shard_paths;
  std::error_code ec;
  std::filesystem::directory_iterator shards(data, ec);
  if (ec) {
    std::fprintf(stderr, "predrecon-eval-spm: --data=%s: %s\n", data.c_str(), ec.message().c_str());
    return 1;
  }
  for (const auto& e : shards)
    if (e.path().filename().string().rfind("shard_", 0) == 0 && e.path().extension() == ".bin")
      shard_paths.push_back(e.path().string());
  std::sort(shard_paths.begin(), shard_paths.end());
  struct Pair {
    std::vector<Eigen::Vector3f> input, truth;
    float completeness;
  };
  std::vector<Pair> pairs;
  for (const std::string& path : shard_paths) {
    auto shard = spm::ReadShard(path);
    if (!shard.ok()) {
      std::fprintf(stderr, "predrecon-eval-spm: %s\n", shard.status().ToString().c_str());
      return 1;
    }
    for (const spm::BuildingRecord& r : *shard)
      if (r.split == split)
        for (const spm::PartialView& v : r.views) pairs.push_back({v.points_m, r.target_m, v.completeness});
  }
  if (absl::GetFlag(FLAGS_max_pairs) > 0 && static_cast<int>(pairs.size()) > absl::GetFlag(FLAGS_max_pairs))
    pairs.resize(absl::GetFlag(FLAGS_max_pairs));
  if (pairs.empty()) {
    std::fprintf(stderr, "predrecon-eval-spm: no %s pairs in %s\n", split_name.c_str(), data.c_str());
    return 1;
  }
  std::printf("%zu %s pairs from %zu shards; %zu methods; %d LibTorch threads\n", pairs.size(), split_name.c_str(),
              shard_paths.size(), methods.size(), absl::GetFlag(FLAGS_threads));

  std::vector<Score> sums(methods.size());
  std::vector<std::vector<double>> latency(methods.size());
  const auto t0 = std::chrono::steady_clock::now();
  for (std::size_t i = 0; i < pairs.size(); ++i) {
    PointCloud3f input;
    input.points_m = pairs[i].input;
    const auto [centre, scale] = Frame(pairs[i].input, pairs[i].truth);
    std::mt19937_64 rng(absl::GetFlag(FLAGS_seed) * 1000003 + i);
    const std::vector<Eigen::Vector3f> truth = Subsample(pairs[i].truth, absl::GetFlag(FLAGS_eval_points), rng);
    for (std::size_t m = 0; m < methods.size(); ++m) {
      const auto start = std::chrono::steady_clock::now();
      const PointCloud3f completed = methods[m].complete(input);
      latency[m].push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count());
      std::mt19937_64 sub(absl::GetFlag(FLAGS_seed) * 7 + i);
      const std::vector<Eigen::Vector3f> points = Subsample(completed.points_m, absl::GetFlag(FLAGS_eval_points), sub);
      const Score s = Compare(points, truth, centre, scale);
      sums[m].cd_l1 += s.cd_l1;
      sums[m].cd_l2 += s.cd_l2;
      sums[m].f_score += s.f_score;
      spm::UnseenPartOptions unseen_options;
      unseen_options.seen_distance_m = absl::GetFlag(FLAGS_unseen_distance_m);
      unseen_options.threshold_m = 0.01 * scale;  // F-score@1 % in the normalised frame
      const spm::UnseenPartScore u = spm::ScoreUnseenPart(pairs[i].input, points, truth, unseen_options);
      if (u.unseen_truth > 0) {
        sums[m].unseen_recall += u.recall;
        sums[m].unseen_precision += u.precision;
        sums[m].unseen_f += u.f_score;
        ++sums[m].unseen_pairs;
      }
      sums[m].scale_error += spm::ScaleError(pairs[i].input, points, truth);
    }
    if ((i + 1) % 20 == 0 || i + 1 == pairs.size()) {
      const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      std::printf("  %zu/%zu pairs  %.0f s  ETA %.0f s\n", i + 1, pairs.size(), elapsed,
                  elapsed / (i + 1) * (pairs.size() - i - 1));
      std::fflush(stdout);
    }
  }
  double completeness = 0;
  for (const Pair& p : pairs) completeness += p.completeness;
  std::string table = absl::StrFormat(
      "| method | CD-L1 (x1e-3) | CD-L2 (x1e-4) | F-score@1%% | unseen part: recall / precision / F@1%% | scale "
      "error | parameters | CPU latency p50 (ms, %d thread%s) |\n"
      "|---|---|---|---|---|---|---|---|\n",
      absl::GetFlag(FLAGS_threads), absl::GetFlag(FLAGS_threads) == 1 ? "" : "s");
  const double n = static_cast<double>(pairs.size());
  for (std::size_t m = 0; m < methods.size(); ++m) {
    const double u = std::max(1, sums[m].unseen_pairs);
    absl::StrAppendFormat(&table, "| %s | %.2f | %.2f | %.1f %% | %.1f / %.1f / **%.1f** %% | %.1f %% | %s | %.1f |\n",
                          methods[m].name, 1e3 * sums[m].cd_l1 / n, 1e4 * sums[m].cd_l2 / n,
                          100.0 * sums[m].f_score / n, 100.0 * sums[m].unseen_recall / u,
                          100.0 * sums[m].unseen_precision / u, 100.0 * sums[m].unseen_f / u,
                          100.0 * sums[m].scale_error / n,
                          methods[m].parameters > 0 ? absl::StrCat(methods[m].parameters) : "-",
                          Median(latency[m]));
  }
  absl::StrAppendFormat(&table,
                        "\n%zu %s pairs (mean completeness %.0f %%), N_C = %d, metrics on %d points. The unseen part: "
                        "the ground truth farther than %.2f m from the input (%d pairs have one), against what the "
                        "method added there (spm_service/completion_metrics.h).\n",
                        pairs.size(), split_name, 100.0 * completeness / n, absl::GetFlag(FLAGS_input_points),
                        absl::GetFlag(FLAGS_eval_points), absl::GetFlag(FLAGS_unseen_distance_m),
                        sums.empty() ? 0 : sums.front().unseen_pairs);
  std::printf("\n%s", table.c_str());
  if (!absl::GetFlag(FLAGS_markdown).empty()) {
    std::ofstream md(absl::GetFlag(FLAGS_markdown));
    md << table;
    if (!md) {
      std::fprintf(stderr, "predrecon-eval-spm: cannot write %s\n", absl::GetFlag(FLAGS_markdown).c_str());
      return 1;
    }
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  predrecon::ParseCommandLine(argc, argv, "predrecon-eval-spm: evaluates SPM, PCN and geometric baselines",
                              "tools/spm_eval_main.cc");
  try {
    return Run();
  } catch (const c10::Error& e) {
    std::fprintf(stderr, "predrecon-eval-spm: LibTorch error: %s\n", e.what_without_backtrace());
    return 1;
  }
}
