// The weights in models/ load, have the architecture the model card says,
// and give a sane prediction: a guard against a corrupted or mismatched
// shipped file.
#include <cmath>
#include <random>
#include <string>

#include <gtest/gtest.h>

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

TEST(ShippedWeightsTest, SpmLoadsAndPredicts) { CheckShipped("spm.weights", "spm", 1397001); }
TEST(ShippedWeightsTest, PcnLoadsAndPredicts) { CheckShipped("pcn.weights", "pcn", 6896713); }

}  // namespace
}  // namespace predrecon::spm
