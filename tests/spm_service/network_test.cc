// Tests of the SPM / PCN networks, their weights file and the training
// losses (spm_service/network.h, internal/training.h). Small point counts
// keep the suite fast on two cores.
#include "spm_service/network.h"

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <random>
#include <set>
#include <string>

#include <gtest/gtest.h>
#include <torch/torch.h>

#include "spm_service/internal/torch_network.h"
#include "spm_service/internal/training.h"

namespace predrecon::spm {
namespace {

// Points on the surface of an axis-aligned box (size_m, resting on z = 0,
// centred on x = y = 0); only faces with y <= max_y when one side is wanted.
PointCloud3f BoxSurface(const Eigen::Vector3f& size_m, int n, uint64_t seed, float max_y = 1e9f) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<float> u(-0.5f, 0.5f);
  PointCloud3f cloud;
  while (static_cast<int>(cloud.size()) < n) {
    Eigen::Vector3f p(u(rng), u(rng), u(rng));
    const int axis = static_cast<int>(rng() % 3);
    p[axis] = (rng() % 2) ? 0.5f : -0.5f;
    p = p.cwiseProduct(size_m);
    p.z() += 0.5f * size_m.z();
    if (p.y() <= max_y) cloud.points_m.push_back(p);
  }
  return cloud;
}

NetworkOptions SmallOptions(Architecture arch) {
  NetworkOptions o;
  o.architecture = arch;
  o.coarse_points = 64;
  o.pcn_coarse_points = 64;
  return o;
}

std::unique_ptr<Network> MakeNet(Architecture arch, uint64_t seed = 3) {
  auto net = Network::Create(SmallOptions(arch), seed);
  EXPECT_TRUE(net.ok()) << net.status();
  return std::move(*net);
}

class NetworkTest : public ::testing::TestWithParam<Architecture> {
 protected:
  void SetUp() override { torch::set_num_threads(2); }
};

TEST(NetworkOptionsTest, DefaultsAreValidAndBadValuesNamed) {
  EXPECT_TRUE(NetworkOptions().Validate().ok());
  NetworkOptions o;
  o.pillar_grid = 30;
  EXPECT_NE(o.Validate().message().find("pillar_grid"), std::string::npos);
  o = NetworkOptions();
  o.point_width = 63;
  EXPECT_NE(o.Validate().message().find("point_width"), std::string::npos);
  EXPECT_FALSE(ParseArchitecture("grnet").ok());
}

TEST(NetworkOptionsTest, DefaultSpmIsSmallAndCheap) {
  auto spm = Network::Create(NetworkOptions());
  NetworkOptions pcn_options;
  pcn_options.architecture = Architecture::kPcn;
  auto pcn = Network::Create(pcn_options);
  ASSERT_TRUE(spm.ok() && pcn.ok());
  // Issue 4: at most a quarter of PCN's parameters; about 1 GFLOP at N_C = 8192 for the CPU target.
  EXPECT_LE(4 * (*spm)->ParameterCount(), (*pcn)->ParameterCount());
  EXPECT_LE(2 * (*spm)->ForwardMacs(8192, 8192), 1'000'000'000u);
}

TEST_P(NetworkTest, OutputShapes) {
  auto net = MakeNet(GetParam());
  const PointCloud3f a = BoxSurface({6, 4, 5}, 300, 1, 0.0f), b = BoxSurface({10, 8, 6}, 300, 2, 0.0f);
  auto out = net->Predict({&a, &b}, 128);
  ASSERT_TRUE(out.ok()) << out.status();
  ASSERT_EQ(out->size(), 2u);
  for (const CompletionResult& r : *out) {
    EXPECT_EQ(r.fine_m.size(), 128u);
    EXPECT_EQ(r.coarse_m.size(), 64u);
    EXPECT_GT(r.scale_m, 0.0);
    EXPECT_DOUBLE_EQ(r.scale_m, std::max(internal::kMinScaleM, r.extent_m.maxCoeff()));
  }
  EXPECT_EQ(PredictedSurface(a, (*out)[0]).size(), 300u + 128u);
  EXPECT_FALSE(net->Predict({&a}, 100).ok());  // not a multiple of 64
  PointCloud3f small = BoxSurface({6, 4, 5}, 10, 1);
  EXPECT_FALSE(net->Predict({&a, &small}, 128).ok());
  small.points_m[0].x() = std::nanf("");
  EXPECT_FALSE(net->Predict({&small}, 128).ok());
}

TEST_P(NetworkTest, PermutationInvariant) {
  auto net = MakeNet(GetParam());
  const PointCloud3f a = BoxSurface({8, 6, 5}, 400, 4, 0.5f);
  PointCloud3f shuffled = a;
  std::shuffle(shuffled.points_m.begin(), shuffled.points_m.end(), std::mt19937_64(9));
  auto x = net->Predict({&a}, 128), y = net->Predict({&shuffled}, 128);
  ASSERT_TRUE(x.ok() && y.ok());
  for (std::size_t i = 0; i < 128; ++i) {
    EXPECT_LT(((*x)[0].fine_m.points_m[i] - (*y)[0].fine_m.points_m[i]).norm(), 1e-3f) << i;
  }
  EXPECT_NEAR((*x)[0].scale_m, (*y)[0].scale_m, 1e-4);
}

TEST_P(NetworkTest, TranslationEquivariant) {
  auto net = MakeNet(GetParam());
  const PointCloud3f a = BoxSurface({8, 6, 5}, 400, 5, 0.5f);
  const Eigen::Vector3f shift(12.5f, -7.0f, 3.0f);
  PointCloud3f moved = a;
  for (auto& p : moved.points_m) p += shift;
  auto x = net->Predict({&a}, 128), y = net->Predict({&moved}, 128);
  ASSERT_TRUE(x.ok() && y.ok());
  for (std::size_t i = 0; i < 128; ++i) {
    EXPECT_LT(((*x)[0].fine_m.points_m[i] + shift - (*y)[0].fine_m.points_m[i]).norm(), 2e-3f) << i;
  }
}

INSTANTIATE_TEST_SUITE_P(Architectures, NetworkTest, ::testing::Values(Architecture::kSpm, Architecture::kPcn),
                         [](const auto& info) { return ArchitectureName(info.param); });

TEST(ChamferTest, MatchesDenseReference) {
  torch::manual_seed(1);
  const torch::Tensor a = torch::randn({2, 70, 3}), b = torch::randn({2, 90, 3});
  const internal::ChamferTerms t = internal::Chamfer(a, b, /*chunk=*/16);
  const torch::Tensor d = (a.unsqueeze(2) - b.unsqueeze(1)).pow(2).sum(3);  // (2, 70, 90)
  EXPECT_TRUE(torch::allclose(t.a_to_b_sq, std::get<0>(d.min(2)), 1e-4, 1e-5));
  EXPECT_TRUE(torch::allclose(t.b_to_a_sq, std::get<0>(d.min(1)), 1e-4, 1e-5));
  const torch::Tensor l2 = std::get<0>(d.min(2)).mean(1) + std::get<0>(d.min(1)).mean(1);
  EXPECT_TRUE(torch::allclose(internal::ChamferL2(t), l2, 1e-4, 1e-5));
}

// The unseen term: the target points farther than 0.2 m from the input, each
// to its nearest fine point, averaged; the seen target point does not count.
TEST(TrainingTest, TheUnseenTermAveragesOnlyTheTargetTheInputDoesNotShow) {
  internal::ForwardOutput out;
  out.centroid_m = torch::zeros({1, 3});
  out.scale_m = torch::ones({1});
  out.extent_m = torch::ones({1, 3});
  out.fine_n = torch::tensor({0.0f, 0.0f, 0.0f, 1.0f, 0.0f, 0.0f}).view({1, 2, 3});
  out.coarse_n = out.fine_n.clone();
  const torch::Tensor input = torch::tensor({0.0f, 0.0f, 0.1f}).view({1, 1, 3});
  // Seen (0.1 m from the input), found (on a fine point), missed by 1 m.
  const torch::Tensor target = torch::tensor({0.0f, 0.0f, 0.0f, 1.0f, 0.0f, 0.0f, 2.0f, 0.0f, 0.0f}).view({1, 3, 3});
  internal::LossOptions options;
  EXPECT_EQ(internal::Loss(out, target, options, input).unseen.item<double>(), 0.0);  // off by default
  options.unseen_weight = 2.0;
  const internal::LossTerms with = internal::Loss(out, target, options, input);
  EXPECT_NEAR(with.unseen.item<double>(), 0.5, 1e-5);
  const internal::LossTerms without = internal::Loss(out, target, internal::LossOptions{}, input);
  EXPECT_NEAR(with.total.item<double>() - without.total.item<double>(), 1.0, 1e-5);
}

// Four partial boxes (one side seen) -> their complete surfaces: the loss must fall by a large factor.
TEST(TrainingTest, TinyOverfitOnFourSamples) {
  // One thread: OpenMP's spinning barriers between the many small ops of a
  // training step made two threads several times slower on a loaded machine.
  torch::set_num_threads(1);
  TuneAllocatorForTensors();
  NetworkOptions options = SmallOptions(Architecture::kSpm);
  options.coarse_points = 128;
  auto created = Network::Create(options, 7);
  ASSERT_TRUE(created.ok());
  std::unique_ptr<Network> network = std::move(*created);
  internal::CompletionNet& net = internal::TorchModule(*network);
  std::vector<torch::Tensor> in, gt;
  const Eigen::Vector3f sizes[4] = {{6, 4, 5}, {12, 8, 6}, {9, 9, 12}, {20, 10, 8}};
  for (int i = 0; i < 4; ++i) {
    const PointCloud3f partial = BoxSurface(sizes[i], 256, 10 + i, 0.0f), complete = BoxSurface(sizes[i], 256, 20 + i);
    in.push_back(internal::CloudsToTensor({&partial})[0]);
    gt.push_back(internal::CloudsToTensor({&complete})[0]);
  }
  const torch::Tensor input = torch::stack(in), target = torch::stack(gt);
  torch::optim::Adam adam(net->parameters(), torch::optim::AdamOptions(3e-3));
  net->train();
  torch::manual_seed(1);
  double first = 0, last = 0;
  auto eval_loss = [&] {
    torch::NoGradGuard no_grad;
    return internal::Loss(net->Forward(input, 256, false), target, {});
  };
  first = eval_loss().total.item<double>();
  for (int step = 0; step < 100; ++step) {
    const internal::LossTerms loss = internal::Loss(net->Forward(input, 256, true), target, {});
    adam.zero_grad();
    loss.total.backward();
    adam.step();
  }
  const internal::LossTerms end = eval_loss();
  last = end.total.item<double>();
  std::printf("coarse %.4f fine %.4f scale %.5f\n", end.coarse.item<double>(), end.fine.item<double>(),
              end.scale.item<double>());
  net->eval();
  // CD-L1 of 128 coarse / 256 fine points against 256 targets has a floor
  // near 0.1 (point spacing), so a factor of 3 is most of the way there.
  EXPECT_LT(last, first / 3.0) << "first " << first << " last " << last;
  std::printf("tiny overfit: loss %.4f -> %.4f in 100 steps\n", first, last);
}

// Points on the complete surface of an axis-aligned box with half-extents
// half_m about centre_m: each point on a face chosen in proportion to its area.
torch::Tensor BoxSurfaceTensor(const Eigen::Vector3f& half_m, const Eigen::Vector3f& centre_m, int n,
                               std::mt19937_64& rng) {
  std::uniform_real_distribution<float> u(-1.f, 1.f), pick(0.f, 1.f);
  const float areas[3] = {half_m.y() * half_m.z(), half_m.x() * half_m.z(), half_m.x() * half_m.y()};
  const float total = areas[0] + areas[1] + areas[2];
  PointCloud3f cloud;
  for (int i = 0; i < n; ++i) {
    Eigen::Vector3f p(u(rng), u(rng), u(rng));
    const float a = pick(rng) * total;
    const int axis = a < areas[0] ? 0 : a < areas[0] + areas[1] ? 1 : 2;
    p[axis] = pick(rng) < 0.5f ? -1.f : 1.f;
    cloud.points_m.push_back(p.cwiseProduct(half_m) + centre_m);
  }
  return internal::CloudsToTensor({&cloud})[0];
}

// The scale estimation header alone (Eq. 2's per-axis scales), trained with
// the training loss's Huber term for a few hundred steps on complete box
// surfaces of random known half-extents: on held-out boxes each estimated
// half-extent is within 15 % of the true one. The completion header is tiny
// and untouched (only the scale header's parameters are optimised).
TEST(TrainingTest, ScaleHeaderEstimatesBoxExtentsAfterAShortFit) {
  // One thread: hundreds of small steps; on a loaded machine OpenMP's
  // spinning barriers would cost more than a second thread gains.
  torch::set_num_threads(1);
  TuneAllocatorForTensors();
  torch::manual_seed(4);
  NetworkOptions options;
  options.coarse_points = 16;
  options.point_width = 8;
  options.pillar_grid = 8;
  options.conv_width1 = options.conv_width2 = options.conv_width3 = 8;
  options.global_width = options.coarse_hidden = 16;
  options.fold_hidden = 8;
  auto created = Network::Create(options, 9);
  ASSERT_TRUE(created.ok()) << created.status();
  std::unique_ptr<Network> network = std::move(*created);
  internal::CompletionNet& net = internal::TorchModule(*network);
  const std::set<std::string> header = {"s1", "s2", "s3_local", "s3_global", "reg1", "reg2", "off1", "off2"};
  std::vector<torch::Tensor> params;
  int64_t count = 0;
  for (const auto& item : net->named_parameters()) {
    if (header.count(item.key().substr(0, item.key().find('.')))) {
      params.push_back(item.value());
      count += item.value().numel();
    }
  }
  ASSERT_EQ(static_cast<uint64_t>(count), network->ScaleHeaderParameterCount());

  constexpr int kBatch = 8, kInput = 256, kTarget = 512;
  std::mt19937_64 rng(21);
  std::uniform_real_distribution<float> half(2.f, 12.f), centre(-20.f, 20.f);
  // Input samples and a denser ground truth of the same boxes (as the training data has).
  auto make_batch = [&](torch::Tensor* input, torch::Tensor* target, std::vector<Eigen::Vector3f>* halves) {
    std::vector<torch::Tensor> in, gt;
    for (int b = 0; b < kBatch; ++b) {
      const Eigen::Vector3f h(half(rng), half(rng), half(rng)), c(centre(rng), centre(rng), centre(rng) + 20.f);
      in.push_back(BoxSurfaceTensor(h, c, kInput, rng));
      gt.push_back(BoxSurfaceTensor(h, c, kTarget, rng));
      if (halves) halves->push_back(h);
    }
    *input = torch::stack(in);
    *target = torch::stack(gt);
  };
  const std::vector<torch::Tensor> before = [&] {
    std::vector<torch::Tensor> copy;
    for (const auto& p : net->parameters()) copy.push_back(p.detach().clone());
    return copy;
  }();
  torch::optim::Adam adam(params, torch::optim::AdamOptions(1e-2));
  net->train();
  const int kSteps = 300;
  for (int step = 0; step < kSteps; ++step) {
    if (step == 200) static_cast<torch::optim::AdamOptions&>(adam.param_groups()[0].options()).lr(3e-3);
    torch::Tensor input, target;
    make_batch(&input, &target, nullptr);
    const internal::LossTerms loss = internal::Loss(net->Forward(input, 16, /*random_seeds=*/true), target, {});
    adam.zero_grad();
    loss.scale.backward();
    adam.step();
  }
  net->eval();
  // Only the scale header moved.
  const auto after = net->named_parameters();
  for (std::size_t i = 0; i < after.size(); ++i) {
    const bool in_header = header.count(after[i].key().substr(0, after[i].key().find('.'))) > 0;
    EXPECT_EQ(in_header, !torch::equal(after[i].value(), before[i])) << after[i].key();
  }

  torch::Tensor input, target;
  std::vector<Eigen::Vector3f> halves;
  make_batch(&input, &target, &halves);
  torch::NoGradGuard no_grad;
  const internal::ForwardOutput out = net->Forward(input, 16, /*random_seeds=*/false);
  double worst = 0.0, mean = 0.0;
  for (int b = 0; b < kBatch; ++b) {
    for (int axis = 0; axis < 3; ++axis) {
      const double estimate = out.extent_m[b][axis].item<double>(), truth = halves[b][axis];
      const double error = std::abs(estimate - truth) / truth;
      worst = std::max(worst, error);
      mean += error / (3 * kBatch);
      EXPECT_LT(error, 0.15) << "box " << b << " axis " << axis << ": estimate " << estimate << " m, true " << truth
                             << " m";
    }
  }
  std::printf("scale header after %d steps: held-out per-axis error mean %.1f %%, worst %.1f %%\n", kSteps,
              100 * mean, 100 * worst);
}

class WeightsTest : public ::testing::Test {
 protected:
  std::string Path(const std::string& name) {
    return (std::filesystem::temp_directory_path() / ("spm_weights_test_" + std::to_string(::getpid()) + name)).string();
  }
  static std::string ReadAll(const std::string& path) {
    std::ifstream f(path, std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(f), {});
  }
  static void WriteAll(const std::string& path, const std::string& data) {
    std::ofstream(path, std::ios::binary | std::ios::trunc) << data;
  }
};

TEST_F(WeightsTest, RoundTripGivesIdenticalOutputs) {
  for (Architecture arch : {Architecture::kSpm, Architecture::kPcn}) {
    auto net = MakeNet(arch, 11);
    const std::string path = Path(ArchitectureName(arch));
    ASSERT_TRUE(net->Save(path, {"test-model", "7", "line one\nline two"}).ok());
    auto loaded = Network::Load(path, ArchitectureName(arch));
    ASSERT_TRUE(loaded.ok()) << loaded.status();
    EXPECT_EQ((*loaded)->metadata().model_id, "test-model");
    EXPECT_EQ((*loaded)->metadata().notes, "line one\nline two");
    EXPECT_EQ((*loaded)->ParameterCount(), net->ParameterCount());
    const PointCloud3f a = BoxSurface({8, 6, 5}, 200, 3, 0.0f);
    auto x = net->Predict({&a}, 128), y = (*loaded)->Predict({&a}, 128);
    ASSERT_TRUE(x.ok() && y.ok());
    for (std::size_t i = 0; i < 128; ++i) EXPECT_EQ((*x)[0].fine_m.points_m[i], (*y)[0].fine_m.points_m[i]);
    std::filesystem::remove(path);
  }
}

// The confidence head: one probability per fine point, the rest of the
// network untouched by adding it, saved and loaded with the weights.
TEST_F(WeightsTest, ConfidenceHeadKeepsThePredictionAndRoundTrips) {
  for (Architecture arch : {Architecture::kSpm, Architecture::kPcn}) {
    auto base = MakeNet(arch, 5);
    auto headed = internal::WithConfidenceHead(*base, 16, 0.4, 9);
    ASSERT_TRUE(headed.ok()) << headed.status();
    EXPECT_EQ((*headed)->options().confidence_hidden, 16);
    EXPECT_GT((*headed)->ParameterCount(), base->ParameterCount());
    const PointCloud3f a = BoxSurface({8, 6, 5}, 200, 3, 0.0f);
    auto x = base->Predict({&a}, 128), y = (*headed)->Predict({&a}, 128);
    ASSERT_TRUE(x.ok() && y.ok());
    EXPECT_TRUE((*x)[0].confidence.empty());
    ASSERT_EQ((*y)[0].confidence.size(), 128u);
    for (std::size_t i = 0; i < 128; ++i) {
      EXPECT_EQ((*x)[0].fine_m.points_m[i], (*y)[0].fine_m.points_m[i]);
      EXPECT_GE((*y)[0].confidence[i], 0.0f);
      EXPECT_LE((*y)[0].confidence[i], 1.0f);
    }
    // M_P carries the confidences: 1 for the input, the head's for the rest.
    const PointCloud3f surface = PredictedSurface(a, (*y)[0]);
    ASSERT_EQ(surface.confidence.size(), surface.size());
    EXPECT_EQ(surface.confidence.front(), 1.0f);
    EXPECT_EQ(surface.confidence.back(), (*y)[0].confidence.back());
    EXPECT_TRUE(PredictedSurface(a, (*x)[0]).confidence.empty());

    const std::string path = Path("conf_" + ArchitectureName(arch));
    ASSERT_TRUE((*headed)->Save(path).ok());
    auto loaded = Network::Load(path);
    ASSERT_TRUE(loaded.ok()) << loaded.status();
    EXPECT_EQ((*loaded)->options().confidence_hidden, 16);
    EXPECT_DOUBLE_EQ((*loaded)->options().confidence_distance_m, 0.4);
    auto z = (*loaded)->Predict({&a}, 128);
    ASSERT_TRUE(z.ok());
    EXPECT_EQ((*z)[0].confidence, (*y)[0].confidence);
    std::filesystem::remove(path);
  }
  NetworkOptions bad = SmallOptions(Architecture::kSpm);
  bad.confidence_hidden = 2;
  EXPECT_NE(bad.Validate().message().find("confidence_hidden"), std::string::npos);
  bad.confidence_hidden = 0;
  bad.confidence_distance_m = 0.0;
  EXPECT_NE(bad.Validate().message().find("confidence_distance_m"), std::string::npos);
}

TEST(TrainingTest, RocAucRanksAndCountsTiesHalf) {
  const torch::Tensor labels = torch::tensor({0.f, 0.f, 1.f, 1.f});
  EXPECT_DOUBLE_EQ(internal::RocAuc(torch::tensor({0.1f, 0.2f, 0.8f, 0.9f}), labels), 1.0);
  EXPECT_DOUBLE_EQ(internal::RocAuc(torch::tensor({0.9f, 0.8f, 0.2f, 0.1f}), labels), 0.0);
  EXPECT_DOUBLE_EQ(internal::RocAuc(torch::tensor({0.5f, 0.5f, 0.5f, 0.5f}), labels), 0.5);
  // One positive above both negatives, one tied with one of them: (1 + 0.75) / 2.
  EXPECT_DOUBLE_EQ(internal::RocAuc(torch::tensor({0.1f, 0.5f, 0.5f, 0.9f}), labels), 0.875);
  EXPECT_DOUBLE_EQ(internal::RocAuc(torch::tensor({0.1f, 0.2f}), torch::tensor({1.f, 1.f})), 0.5);
}

// Labels: a fine point within the distance of the target is right. Then the
// head alone, trained on a frozen network whose prediction is partly right
// (the seen side) and partly wrong, learns to rank them: its ROC AUC on the
// training clouds rises well above chance.
TEST(TrainingTest, ConfidenceHeadLearnsWhichPredictedPointsAreRight) {
  torch::set_num_threads(1);
  internal::ForwardOutput fake;
  fake.centroid_m = torch::zeros({1, 3});
  fake.scale_m = torch::ones({1});
  fake.fine_n = torch::tensor({0.f, 0.f, 0.f, 2.f, 0.f, 0.f}).view({1, 2, 3});
  const torch::Tensor target = torch::tensor({0.1f, 0.f, 0.f, 5.f, 5.f, 5.f}).view({1, 2, 3});
  const torch::Tensor labels = internal::ConfidenceLabels(fake, target, 0.25);
  EXPECT_EQ(labels[0][0].item<float>(), 1.0f);
  EXPECT_EQ(labels[0][1].item<float>(), 0.0f);

  NetworkOptions options = SmallOptions(Architecture::kSpm);
  options.confidence_hidden = 16;
  options.confidence_distance_m = 1.0;
  auto created = Network::Create(options, 4);
  ASSERT_TRUE(created.ok());
  internal::CompletionNet& net = internal::TorchModule(**created);
  std::vector<torch::Tensor> in, gt;
  const Eigen::Vector3f sizes[4] = {{6, 4, 5}, {12, 8, 6}, {9, 9, 12}, {20, 10, 8}};
  for (int i = 0; i < 4; ++i) {
    const PointCloud3f partial = BoxSurface(sizes[i], 256, 30 + i, 0.0f), complete = BoxSurface(sizes[i], 1024, 40 + i);
    in.push_back(internal::CloudsToTensor({&partial})[0]);
    gt.push_back(internal::CloudsToTensor({&complete})[0]);
  }
  const torch::Tensor input = torch::stack(in), truth = torch::stack(gt);
  internal::ForwardOutput out;
  {
    torch::NoGradGuard no_grad;
    out = net->Forward(input, 256, false);
  }
  const torch::Tensor right = internal::ConfidenceLabels(out, truth, options.confidence_distance_m);
  const double share = right.mean().item<double>();
  ASSERT_GT(share, 0.02);
  ASSERT_LT(share, 0.98);
  torch::optim::Adam adam(net->ConfidenceParameters(), torch::optim::AdamOptions(1e-2));
  const std::vector<torch::Tensor> frozen_before = {net->parameters()[0].clone()};
  const double auc_before = internal::RocAuc(net->ConfidenceLogit(out), right);
  double first = 0, last = 0;
  for (int step = 0; step < 200; ++step) {
    const torch::Tensor loss = internal::ConfidenceLoss(net->ConfidenceLogit(out), right);
    if (step == 0) first = loss.item<double>();
    last = loss.item<double>();
    adam.zero_grad();
    loss.backward();
    adam.step();
  }
  const double auc_after = internal::RocAuc(net->ConfidenceLogit(out), right);
  std::printf("confidence head: %.0f %% right; cross-entropy %.3f -> %.3f, ROC AUC %.2f -> %.2f\n", 100 * share, first,
              last, auc_before, auc_after);
  EXPECT_LT(last, first);
  EXPECT_GT(auc_after, 0.8);
  EXPECT_TRUE(torch::equal(net->parameters()[0], frozen_before[0]));  // only the head trained
}

TEST_F(WeightsTest, RejectsCorruptedAndMismatchedFiles) {
  auto net = MakeNet(Architecture::kSpm);
  const std::string path = Path("good"), bad = Path("bad");
  ASSERT_TRUE(net->Save(path).ok());
  const std::string good = ReadAll(path);

  EXPECT_EQ(Network::Load(path, "pcn").status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(Network::Load(Path("missing")).status().code(), absl::StatusCode::kNotFound);

  std::string data = good;
  data[0] = 'X';  // magic
  WriteAll(bad, data);
  EXPECT_EQ(Network::Load(bad).status().code(), absl::StatusCode::kDataLoss);

  data = good;
  data[8] = 9;  // format version
  WriteAll(bad, data);
  EXPECT_EQ(Network::Load(bad).status().code(), absl::StatusCode::kFailedPrecondition);

  data = good;
  data[data.size() - 100] ^= 0x5a;  // a tensor byte
  WriteAll(bad, data);
  auto corrupted = Network::Load(bad);
  EXPECT_EQ(corrupted.status().code(), absl::StatusCode::kDataLoss);
  EXPECT_NE(corrupted.status().message().find("checksum"), std::string::npos) << corrupted.status();

  WriteAll(bad, good.substr(0, good.size() / 2));  // truncated
  EXPECT_EQ(Network::Load(bad).status().code(), absl::StatusCode::kDataLoss);

  data = good;  // another architecture's hyper-parameters under the same tensors
  const std::size_t at = data.find("point_width=64");
  ASSERT_NE(at, std::string::npos);
  data.replace(at, 14, "point_width=32");
  WriteAll(bad, data);
  EXPECT_FALSE(Network::Load(bad).ok());
  std::filesystem::remove(path);
  std::filesystem::remove(bad);
}

}  // namespace
}  // namespace predrecon::spm
