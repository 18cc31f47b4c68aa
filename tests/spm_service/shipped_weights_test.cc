// The weights in models/ load, have the architecture the model card says,
// and give a sane prediction: a guard against a corrupted or mismatched
// shipped file.
#include <cmath>
#include <cstdio>
#include <random>
#include <string>

#include <gtest/gtest.h>

#include "spm_service/baselines.h"
#include "spm_service/completion_metrics.h"
#include "spm_service/dataset.h"
#include "spm_service/internal/training.h"
#include "spm_service/network.h"

namespace predrecon::spm {
namespace {

// Area-weighted samples of the walls of a 20 x 12 x 8 m box seen from one long side and one end.
PointCloud3f PartialBox() {
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  PointCloud3f cloud;
  for (int i = 0; i < 4096; ++i) {
    const float z = 8.0f * u(rng);
    if (u(rng) < 0.625f) cloud.points_m.emplace_back(-10.0f + 20.0f * u(rng), -6.0f, z);  // long side
    else cloud.points_m.emplace_back(10.0f, -6.0f + 12.0f * u(rng), z);                      // end
  }
  return cloud;
}

void CheckShipped(const std::string& file, const std::string& arch, uint64_t parameters) {
  TuneAllocatorForTensors();
  auto net = Network::Load(std::string(PREDRECON_MODELS_DIR) + "/" + file, arch);
  ASSERT_TRUE(net.ok()) << net.status();
  EXPECT_EQ((*net)->ParameterCount(), parameters);
  const PointCloud3f input = PartialBox();
  auto result = (*net)->Predict({&input}, 2048);
  ASSERT_TRUE(result.ok()) << result.status();
  const CompletionResult& r = result->front();
  ASSERT_EQ(r.fine_m.size(), 2048u);
  for (const Eigen::Vector3f& p : r.fine_m.points_m) ASSERT_TRUE(p.allFinite());
  // The box's largest half-extent about the input centroid is about 13 m;
  // a trained scale header is within a factor of two.
  EXPECT_GT(r.scale_m, 6.5) << file;
  EXPECT_LT(r.scale_m, 26.0) << file;
}

TEST(ShippedWeightsTest, SpmLoadsAndPredicts) { CheckShipped("spm.weights", "spm", 1401258); }
TEST(ShippedWeightsTest, PcnLoadsAndPredicts) { CheckShipped("pcn.weights", "pcn", 6896713); }

// CD-L1 of `completed` against `truth` in the evaluation's frame (input
// centroid, twice the truth's largest half-extent about it), as
// predrecon-eval-spm scores it.
double CdL1(const std::vector<Eigen::Vector3f>& input, const std::vector<Eigen::Vector3f>& completed,
            const std::vector<Eigen::Vector3f>& truth) {
  Eigen::Vector3f c = Eigen::Vector3f::Zero();
  for (const Eigen::Vector3f& p : input) c += p;
  c /= static_cast<float>(input.size());
  float s = 0;
  for (const Eigen::Vector3f& p : truth) s = std::max(s, (p - c).cwiseAbs().maxCoeff());
  auto tensor = [&](const std::vector<Eigen::Vector3f>& points) {
    torch::Tensor t = torch::empty({1, static_cast<int64_t>(points.size()), 3});
    float* d = t.data_ptr<float>();
    for (size_t i = 0; i < points.size(); ++i) {
      for (int k = 0; k < 3; ++k) d[3 * i + k] = (points[i][k] - c[k]) / (2.0f * s);
    }
    return t;
  };
  return internal::ChamferL1(internal::Chamfer(tensor(completed), tensor(truth))).item<double>();
}

// The small committed test set (tests/data/spm_small: 6 procedural buildings
// of seeds 40001-40006, far from the training seeds, one mission-like
// partial view each; predrecon-spm-data --buildings=6 --views=1 --seed=40001
// --input_points=4096 --target_points=8192 --val_fraction=0 --test_fraction=1):
// the shipped SPM completes them closer to the truth than the bounding box,
// and the points its confidence head is confident of are the better ones.
TEST(ShippedWeightsTest, SpmBeatsTheBoundingBoxOnTheSmallTestSet) {
  TuneAllocatorForTensors();
  auto net = Network::Load(std::string(PREDRECON_MODELS_DIR) + "/spm.weights", "spm");
  ASSERT_TRUE(net.ok()) << net.status();
  auto shard = ReadShard(std::string(PREDRECON_SOURCE_DIR) + "/tests/data/spm_small/shard_00000.bin");
  ASSERT_TRUE(shard.ok()) << shard.status();
  double spm_cd = 0, box_cd = 0, spm_unseen = 0, box_unseen = 0;
  // The confidence head: the unseen part's precision of the points it is
  // confident of (>= 0.5) against that of all the SPM added.
  double all_precision = 0, confident_precision = 0;
  int64_t confident_added = 0, all_added = 0;
  ASSERT_GT((*net)->options().confidence_hidden, 0);
  int pairs = 0;
  for (const BuildingRecord& record : *shard) {
    for (const PartialView& view : record.views) {
      PointCloud3f input;
      input.points_m = view.points_m;
      auto result = (*net)->Predict({&input}, 8192);
      ASSERT_TRUE(result.ok()) << result.status();
      const PointCloud3f spm = PredictedSurface(input, result->front());
      const PointCloud3f box = BoxCompletion(input);
      spm_cd += CdL1(input.points_m, spm.points_m, record.target_m);
      box_cd += CdL1(input.points_m, box.points_m, record.target_m);
      spm_unseen += ScoreUnseenPart(input.points_m, spm.points_m, record.target_m).f_score;
      box_unseen += ScoreUnseenPart(input.points_m, box.points_m, record.target_m).f_score;
      ASSERT_EQ(spm.confidence.size(), spm.size());
      PointCloud3f confident;
      for (std::size_t i = 0; i < spm.size(); ++i) {
        if (spm.confidence[i] >= 0.5f) confident.points_m.push_back(spm.points_m[i]);
      }
      const UnseenPartScore all = ScoreUnseenPart(input.points_m, spm.points_m, record.target_m);
      const UnseenPartScore kept = ScoreUnseenPart(input.points_m, confident.points_m, record.target_m);
      all_precision += all.precision * all.added;
      all_added += all.added;
      confident_precision += kept.precision * kept.added;
      confident_added += kept.added;
      ++pairs;
    }
  }
  ASSERT_EQ(pairs, 6);
  ASSERT_GT(confident_added, 100);
  ASSERT_LT(confident_added, all_added);
  std::printf("unseen-part precision@0.2 m: all %lld added points %.1f %%, the %lld at confidence >= 0.5 %.1f %%\n",
              static_cast<long long>(all_added), 100.0 * all_precision / all_added,
              static_cast<long long>(confident_added), 100.0 * confident_precision / confident_added);
  EXPECT_GT(confident_precision / confident_added, 1.5 * all_precision / all_added);
  std::printf("CD-L1 x1e-3: SPM %.2f, box %.2f; unseen-part F@0.2 m: SPM %.1f %%, box %.1f %%\n", 1e3 * spm_cd / pairs,
              1e3 * box_cd / pairs, 100.0 * spm_unseen / pairs, 100.0 * box_unseen / pairs);
  EXPECT_LT(spm_cd, 0.9 * box_cd);
}

}  // namespace
}  // namespace predrecon::spm
