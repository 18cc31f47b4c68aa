#include "core/point_cloud_io.h"

#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>

namespace predrecon {
namespace {

PointCloud3f Cloud(int n, bool normals) {
  PointCloud3f c;
  for (int i = 0; i < n; ++i) {
    c.points_m.emplace_back(0.5f * i, -1.0f * i, 2.0f);
    if (normals) c.normals.emplace_back(0, 0, 1);
  }
  return c;
}

std::string Temp(const std::string& name) { return (std::filesystem::path(::testing::TempDir()) / name).string(); }

TEST(PointCloudIoTest, PlyAndPcdRoundTrip) {
  for (bool normals : {false, true}) {
    for (const char* ext : {".ply", ".pcd"}) {
      const std::string path = Temp(std::string("cloud") + (normals ? "_n" : "") + ext);
      const PointCloud3f cloud = Cloud(50, normals);
      ASSERT_TRUE((std::string(ext) == ".ply" ? WritePly(path, cloud) : WritePcd(path, cloud)).ok());
      auto back = ReadPointCloud(path);
      ASSERT_TRUE(back.ok()) << back.status();
      EXPECT_EQ(back->points_m, cloud.points_m) << path;
      EXPECT_EQ(back->has_normals(), normals) << path;
    }
  }
}

TEST(PointCloudIoTest, ReadErrors) {
  EXPECT_EQ(ReadPointCloud(Temp("missing.ply")).status().code(), absl::StatusCode::kNotFound);
  const std::string bad = Temp("bad.ply");
  std::ofstream(bad) << "not a ply";
  EXPECT_EQ(ReadPointCloud(bad).status().code(), absl::StatusCode::kInvalidArgument);
  const std::string txt = Temp("cloud.txt");
  std::ofstream(txt) << "1 2 3";
  EXPECT_EQ(ReadPointCloud(txt).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_FALSE(WritePly(Temp("empty.ply"), PointCloud3f()).ok());
}

TEST(PointCloudIoTest, DownsampleIsExactDeterministicAndUniform) {
  const PointCloud3f cloud = Cloud(10000, true);
  const PointCloud3f a = Downsample(cloud, 8192, 3);
  EXPECT_EQ(a.size(), 8192u);
  EXPECT_EQ(a.normals.size(), 8192u);
  EXPECT_EQ(Downsample(cloud, 8192, 3).points_m, a.points_m);
  EXPECT_NE(Downsample(cloud, 8192, 4).points_m, a.points_m);
  EXPECT_EQ(Downsample(cloud, 20000, 3).size(), 10000u);  // fewer than asked: all of them
  // Uniform: each half of the input keeps about half of the sample.
  int first_half = 0;
  for (const auto& p : Downsample(cloud, 1000, 9).points_m) first_half += p.x() < 2500.0f;
  EXPECT_NEAR(first_half, 500, 60);
}

}  // namespace
}  // namespace predrecon
