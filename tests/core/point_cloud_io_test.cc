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
      if (normals) {
        EXPECT_EQ(back->normals, cloud.normals) << path;
      }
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

// What fuzz/point_cloud found in PCL's readers (fuzz/regressions/point_cloud/
// holds the inputs): a header that promises more than the file holds, or is
// malformed, is refused, never read past or trusted for an allocation.
TEST(PointCloudIoTest, MalformedOrTruncatedFilesAreRefused) {
  const std::string ply = Temp("short.ply");
  std::ofstream(ply, std::ios::binary) << "ply\nformat binary_little_endian 1.0\nelement vertex 40\n"
                                          "property float x\nproperty float y\nproperty float z\nend_header\n"
                                       << std::string(12, '\0');
  EXPECT_EQ(ReadPointCloud(ply).status().code(), absl::StatusCode::kInvalidArgument);
  const std::string garbage = Temp("garbage.pcd");
  std::ofstream(garbage, std::ios::binary) << "\xff\xdc\xdfv0.7\nVERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\n"
                                              "COUNT 1 1 1\nWIDTH 3\nHEIGHT 1\nPOINTS 3\nDATA ascii\n0 0 0\n1 0 0\n0 1 2\n";
  EXPECT_EQ(ReadPointCloud(garbage).status().code(), absl::StatusCode::kInvalidArgument);
  const std::string huge = Temp("huge.pcd");
  std::ofstream(huge, std::ios::binary) << "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\n"
                                           "WIDTH 2000000000\nHEIGHT 1\nPOINTS 2000000000\nDATA binary\n"
                                        << std::string(24, '\0');
  EXPECT_EQ(ReadPointCloud(huge).status().code(), absl::StatusCode::kInvalidArgument);
}

// The reader is our own: ASCII forms and other tools' layouts still read.
TEST(PointCloudIoTest, AsciiPlyAndPcdRead) {
  const std::string ply = Temp("ascii.ply");
  std::ofstream(ply) << "ply\nformat ascii 1.0\ncomment x\nelement camera 1\nproperty list uchar int ids\n"
                        "element vertex 2\nproperty double x\nproperty double y\nproperty double z\n"
                        "property uchar red\nproperty float nx\nproperty float ny\nproperty float nz\nend_header\n"
                        "3 1 2 3\n1 2 3 255 0 0 1\n4 5 6.5 0 1 0 0\n";
  auto a = ReadPointCloud(ply);
  ASSERT_TRUE(a.ok()) << a.status();
  ASSERT_EQ(a->size(), 2u);
  EXPECT_EQ(a->points_m[1], Eigen::Vector3f(4, 5, 6.5f));
  ASSERT_TRUE(a->has_normals());
  EXPECT_EQ(a->normals[1], Eigen::Vector3f(1, 0, 0));
  const std::string pcd = Temp("ascii.pcd");
  std::ofstream(pcd) << "# .PCD v0.7\nVERSION 0.7\nFIELDS x y z rgb\nSIZE 4 4 4 4\nTYPE F F F U\nCOUNT 1 1 1 1\n"
                        "WIDTH 2\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 2\nDATA ascii\n1 2 3 7\n-1 0.5 2 9\n";
  auto b = ReadPointCloud(pcd);
  ASSERT_TRUE(b.ok()) << b.status();
  ASSERT_EQ(b->size(), 2u);
  EXPECT_EQ(b->points_m[1], Eigen::Vector3f(-1, 0.5f, 2));
  EXPECT_FALSE(b->has_normals());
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
