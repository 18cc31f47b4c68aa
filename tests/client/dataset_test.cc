// The dataset a mission writes survives a full disk (and, by the same
// construction, a crash): every image recorded before the failure is whole
// and in the manifest, the failure names the folder and the reason, and the
// COLMAP model of what was kept can still be written.
#include "client/dataset.h"

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <opencv2/imgcodecs.hpp>

#include "absl/strings/str_cat.h"
#include "client/colmap.h"
#include "core/image_io.h"

namespace predrecon::client {
namespace {

using ::testing::HasSubstr;

ColorImage Gradient(int w, int h, int seed) {
  ColorImage img;
  img.width_px = w;
  img.height_px = h;
  img.rgb.resize(static_cast<std::size_t>(w) * h * 3);
  for (std::size_t i = 0; i < img.rgb.size(); ++i) img.rgb[i] = static_cast<uint8_t>((i * 7 + seed * 31) % 251);
  return img;
}

Pose4 PoseAt(double x) {
  Pose4 p;
  p.position_m = {x, -6.0, 2.0};
  p.yaw_rad = 1.57;
  return p;
}

TEST(DatasetWriterTest, AFullDiskKeepsWhatWasWrittenWholeAndSaysWhere) {
  const std::string folder = ::testing::TempDir() + "/dataset_test_full_" + std::to_string(getpid());
  std::filesystem::remove_all(folder);
  const PinholeCamera camera = PinholeCamera::FromFov(64, 48, 1.2, 0.9, 0.1, 30.0);
  auto writer = DatasetWriter::Create(folder, camera, -0.3, /*write_images=*/true);
  ASSERT_TRUE(writer.ok()) << writer.status();
  for (int i = 0; i < 3; ++i) {
    const ColorImage img = Gradient(64, 48, i);
    ASSERT_TRUE(writer->Add(1.0 + i, PoseAt(i), &img).ok());
  }
  // The disk is full for the 4th image: its temporary (a hidden file beside
  // it) is /dev/full, where every write fails with ENOSPC.
  ASSERT_EQ(symlink("/dev/full", (folder + "/images/.000004.png").c_str()), 0);
  const ColorImage img = Gradient(64, 48, 3);
  auto full = writer->Add(4.0, PoseAt(3), &img);
  ASSERT_FALSE(full.ok());
  EXPECT_EQ(full.status().code(), absl::StatusCode::kUnavailable);
  EXPECT_THAT(std::string(full.status().message()), HasSubstr(folder));
  EXPECT_THAT(std::string(full.status().message()), HasSubstr("stops at 3 images"));
  EXPECT_THAT(std::string(full.status().message()), HasSubstr("No space left on device"));
  EXPECT_FALSE(std::filesystem::exists(folder + "/images/000004.png"));
  EXPECT_EQ(writer->images().size(), 3u);

  // Before Finish (as after a crash): the manifest already lists the three
  // images, and each of them reads back as the image written.
  auto rows = ReadManifest(writer->manifest_path());
  ASSERT_TRUE(rows.ok()) << rows.status();
  ASSERT_EQ(rows->size(), 3u);
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ((*rows)[i].name, absl::StrCat("00000", i + 1, ".png"));
    const cv::Mat back = cv::imread(folder + "/images/" + (*rows)[i].name, cv::IMREAD_COLOR);
    ASSERT_FALSE(back.empty()) << (*rows)[i].name;
    const ColorImage expected = Gradient(64, 48, i);
    EXPECT_EQ(back.at<cv::Vec3b>(5, 7)[2], expected.rgb[(5 * 64 + 7) * 3]);  // OpenCV reads BGR
  }
  // The mission ends there; the model of what was kept is still written.
  ASSERT_TRUE(writer->Finish().ok());
  auto model = ReadColmapText(writer->colmap_folder());
  ASSERT_TRUE(model.ok()) << model.status();
  EXPECT_EQ(model->images.size(), 3u);
  std::filesystem::remove_all(folder);
}

// predrecon-fly --resume: the dataset goes on after the images an
// interrupted run wrote, its rows unchanged (a torn last row goes), the next
// image numbered after them; a row whose image is missing is data loss.
TEST(DatasetWriterTest, ResumeGoesOnAfterTheImagesAlreadyWritten) {
  const std::string folder = ::testing::TempDir() + "/dataset_test_resume_" + std::to_string(getpid());
  std::filesystem::remove_all(folder);
  const PinholeCamera camera = PinholeCamera::FromFov(64, 48, 1.2, 0.9, 0.1, 30.0);
  std::string written;
  {
    auto writer = DatasetWriter::Create(folder, camera, -0.3, /*write_images=*/true);
    ASSERT_TRUE(writer.ok()) << writer.status();
    for (int i = 0; i < 3; ++i) {
      const ColorImage img = Gradient(64, 48, i);
      ASSERT_TRUE(writer->Add(1.0 + i, PoseAt(i), &img).ok());
    }
    std::ifstream in(writer->manifest_path());
    written.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  }  // no Finish: as after a crash
  // The kill cut the 4th row short.
  { std::ofstream(folder + "/manifest.csv", std::ios::app) << "4,000004.png,4.0,1.0"; }
  auto rows = ReadManifest(folder + "/manifest.csv", /*drop_torn_tail=*/true);
  ASSERT_TRUE(rows.ok()) << rows.status();
  ASSERT_EQ(rows->size(), 3u);
  EXPECT_EQ(ReadManifest(folder + "/manifest.csv").status().code(), absl::StatusCode::kDataLoss);
  {
    auto writer = DatasetWriter::Resume(folder, camera, -0.3, true, *rows);
    ASSERT_TRUE(writer.ok()) << writer.status();
    EXPECT_EQ(writer->images().size(), 3u);
    const ColorImage img = Gradient(64, 48, 9);
    auto added = writer->Add(5.0, PoseAt(4), &img);
    ASSERT_TRUE(added.ok()) << added.status();
    EXPECT_EQ(added->image_id, 4u);
    EXPECT_EQ(added->name, "000004.png");
    ASSERT_TRUE(writer->Finish().ok());
  }
  std::ifstream in(folder + "/manifest.csv");
  const std::string now((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_EQ(now.substr(0, written.size()), written);  // the rows before, byte for byte
  auto all = ReadManifest(folder + "/manifest.csv");
  ASSERT_TRUE(all.ok()) << all.status();
  ASSERT_EQ(all->size(), 4u);
  auto model = ReadColmapText(folder + "/colmap");
  ASSERT_TRUE(model.ok()) << model.status();
  EXPECT_EQ(model->images.size(), 4u);
  // An image the manifest lists but the folder lost.
  std::filesystem::remove(folder + "/images/000002.png");
  auto lost = DatasetWriter::Resume(folder, camera, -0.3, true, *all);
  EXPECT_EQ(lost.status().code(), absl::StatusCode::kDataLoss);
  EXPECT_THAT(std::string(lost.status().message()), HasSubstr("000002.png"));
  std::filesystem::remove_all(folder);
}

TEST(DatasetWriterTest, WritingAnImageReplacesItWhole) {
  const std::string path = ::testing::TempDir() + "/dataset_test_atomic_" + std::to_string(getpid()) + ".png";
  ASSERT_TRUE(WritePng(path, Gradient(32, 16, 1)).ok());
  ASSERT_TRUE(WritePng(path, Gradient(32, 16, 2)).ok());
  const cv::Mat back = cv::imread(path, cv::IMREAD_COLOR);
  ASSERT_EQ(back.cols, 32);
  EXPECT_EQ(back.at<cv::Vec3b>(0, 0)[2], Gradient(32, 16, 2).rgb[0]);
  // No temporary is left behind.
  const std::filesystem::path p(path);
  EXPECT_FALSE(std::filesystem::exists(p.parent_path() / ("." + p.filename().string())));
  std::filesystem::remove(path);
  EXPECT_THAT(std::string(WritePng("/nonexistent/folder/x.png", Gradient(32, 16, 1)).message()),
              HasSubstr("/nonexistent/folder/x.png: cannot write: No such file or directory"));
}

}  // namespace
}  // namespace predrecon::client
