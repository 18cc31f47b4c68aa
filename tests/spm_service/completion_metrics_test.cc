// Tests of spm_service/completion_metrics (issue 13, item 3): the unseen-part
// scores on constructed cases, a box seen from one side.
#include "spm_service/completion_metrics.h"

#include <random>

#include <gtest/gtest.h>

namespace predrecon::spm {
namespace {

// Samples of a 10 x 6 x 4 m box's four walls and roof, every `step` metres.
std::vector<Eigen::Vector3f> Box(float step) {
  std::vector<Eigen::Vector3f> out;
  const float sx = 10, sy = 6, sz = 4;
  for (float a = 0; a <= sx; a += step) {
    for (float z = 0; z <= sz; z += step) {
      out.emplace_back(a, 0, z);   // the south wall (y = 0): the side the input shows
      out.emplace_back(a, sy, z);  // north
    }
    for (float b = 0; b <= sy; b += step) out.emplace_back(a, b, sz);  // roof
  }
  for (float b = step; b < sy; b += step) {
    for (float z = 0; z <= sz; z += step) {
      out.emplace_back(0, b, z);
      out.emplace_back(sx, b, z);
    }
  }
  return out;
}

std::vector<Eigen::Vector3f> SouthWall(const std::vector<Eigen::Vector3f>& box) {
  std::vector<Eigen::Vector3f> out;
  for (const Eigen::Vector3f& p : box) {
    if (p.y() == 0.0f) out.push_back(p);
  }
  return out;
}

TEST(CompletionMetricsTest, APerfectCompletionScoresFullyAndTheInputAloneScoresNothing) {
  const std::vector<Eigen::Vector3f> truth = Box(0.1f);
  const std::vector<Eigen::Vector3f> input = SouthWall(truth);
  std::vector<Eigen::Vector3f> perfect = input;
  perfect.insert(perfect.end(), truth.begin(), truth.end());

  const UnseenPartScore full = ScoreUnseenPart(input, perfect, truth);
  EXPECT_GT(full.unseen_truth, static_cast<int>(truth.size() / 2));
  EXPECT_EQ(full.added, full.unseen_truth);
  EXPECT_DOUBLE_EQ(full.recall, 1.0);
  EXPECT_DOUBLE_EQ(full.precision, 1.0);
  EXPECT_DOUBLE_EQ(full.f_score, 1.0);

  const UnseenPartScore none = ScoreUnseenPart(input, input, truth);
  EXPECT_EQ(none.unseen_truth, full.unseen_truth);
  EXPECT_EQ(none.added, 0);
  EXPECT_DOUBLE_EQ(none.recall, 0.0);
  EXPECT_DOUBLE_EQ(none.precision, 0.0);
  EXPECT_DOUBLE_EQ(none.f_score, 0.0);
}

TEST(CompletionMetricsTest, AHalfRightCompletionScoresInBetween) {
  const std::vector<Eigen::Vector3f> truth = Box(0.1f);
  const std::vector<Eigen::Vector3f> input = SouthWall(truth);
  // Adds the true roof, and a wrong north wall 2 m too far out.
  std::vector<Eigen::Vector3f> guess = input;
  int roof = 0, unseen = 0;
  for (const Eigen::Vector3f& p : truth) {
    if (p.y() < 0.2f) continue;
    ++unseen;
    if (p.z() == 4.0f) {
      guess.push_back(p);
      ++roof;
    } else if (p.y() == 6.0f) {
      guess.push_back(p + Eigen::Vector3f(0, 2, 0));
    }
  }
  const UnseenPartScore s = ScoreUnseenPart(input, guess, truth);
  EXPECT_EQ(s.unseen_truth, unseen);
  // The roof is found; the north wall and the end walls are not (the roof's edge
  // points lie within 0.2 m of the walls' top rows, which are found with it).
  EXPECT_GT(s.recall, 0.9 * roof / unseen);
  EXPECT_LT(s.recall, 1.2 * roof / unseen);
  EXPECT_GT(s.precision, 0.4);
  EXPECT_LT(s.precision, 0.7);
  EXPECT_GT(s.f_score, 0.0);
  EXPECT_LT(s.f_score, 1.0);
}

TEST(CompletionMetricsTest, ScaleErrorIsTheRelativeErrorOfTheLargestHalfExtent) {
  const std::vector<Eigen::Vector3f> truth = Box(0.25f);
  const std::vector<Eigen::Vector3f> input = SouthWall(truth);
  EXPECT_NEAR(ScaleError(input, truth, truth), 0.0, 1e-6);
  std::vector<Eigen::Vector3f> longer = truth;
  for (Eigen::Vector3f& p : longer) p.x() = 1.5f * p.x() - 2.5f;  // 15 m long about the same centre (x = 5)
  // About the input's centroid (5, 0, 2) the truth reaches 6 m (to the north
  // wall), the longer box 7.5 m (along x): 1.5 / 6.
  EXPECT_NEAR(ScaleError(input, longer, truth, 1.0), 0.25, 1e-4);
  EXPECT_NEAR(ScaleError(input, longer, truth), 0.25, 0.02);
  // One stray point 50 m out sets the largest extent, not the 99th percentile.
  std::vector<Eigen::Vector3f> stray = truth;
  stray.emplace_back(55.0f, 0.0f, 2.0f);
  EXPECT_NEAR(ScaleError(input, stray, truth, 1.0), (50.0 - 6.0) / 6.0, 1e-4);
  EXPECT_LT(ScaleError(input, stray, truth), 0.02);
}

}  // namespace
}  // namespace predrecon::spm
