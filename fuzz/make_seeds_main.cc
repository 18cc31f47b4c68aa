// predrecon-fuzz-seeds: writes the seed corpus of the fuzz targets
// (fuzz/corpus/<target>/, a few small real inputs each).
//
//   predrecon-fuzz-seeds OUT_DIR [RECORDING.prmission ...]
//   (the committed corpus: predrecon-fuzz-seeds fuzz/corpus out/mission/mission.prmission
//    out/bench_buildings/munich_l_footprint/ours/seed0/mission.prmission)
//
// Synthetic inputs come from the code itself (a small map, the default
// mission configuration, a cube mesh, a small ATSP instance, a COLMAP model);
// from each recording (predrecon-fly --record) it takes the first and a
// middle planning cycle, with the map coarsened to 0.4 m voxels and the point
// clouds downsampled so that each input stays a few tens of kB and one
// execution stays fast; from the first recording also issue 15's reduced
// crash (one predicted point moved to x = -4.58e11 m, and to -1e6 m) into
// OUT_DIR/../regressions/plan_request/. Snapshots in the plan_request and snapshot seeds carry
// their raw (inflated) payload, the form those harnesses take
// (fuzz/fuzz_support.h, SealSnapshot).
#include <cmath>
#include <cstdio>
#include <cstring>
#include <utility>
#include <filesystem>
#include <fstream>
#include <map>
#include <string>
#include <vector>

#include "core/mission_config.h"
#include "core/point_cloud_io.h"
#include "core/proto_convert.h"
#include "core/recorded_mission.h"
#include "core/snapshot_codec.h"
#include "fuzz/fuzz_support.h"
#include "google/protobuf/text_format.h"

namespace predrecon {
namespace {

std::string out_dir;

void Put(const std::string& target, const std::string& name, const std::string& bytes) {
  const std::string dir = out_dir + "/" + target;
  std::filesystem::create_directories(dir);
  std::ofstream(dir + "/" + name, std::ios::binary) << bytes;
  std::printf("%s/%s: %zu bytes\n", target.c_str(), name.c_str(), bytes.size());
}

std::string ReadAll(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

// `content` at `factor` times its voxel edge: a coarse voxel is occupied when
// any of its fine ones is, else free when any is, else unknown; its count is
// the largest of its occupied ones.
SnapshotContent Coarsen(const SnapshotContent& content, int factor) {
  const SnapshotGeometry& g = content.geometry;
  const int bs = g.block_size_vox;
  SnapshotContent out;
  out.geometry = g;
  out.geometry.resolution_m = g.resolution_m * factor;
  out.geometry.dims_vox = (g.dims_vox.array() + factor - 1) / factor;
  out.map_version = content.map_version;
  out.distinct_view_distance_m = content.distinct_view_distance_m;
  out.distinct_view_angle_rad = content.distinct_view_angle_rad;
  const Eigen::Vector3i d = out.geometry.dims_vox;
  std::vector<uint8_t> state(size_t(d.x()) * d.y() * d.z(), 0);
  std::vector<uint16_t> count(state.size(), 0);
  for (const SnapshotBlock& b : content.blocks) {
    size_t next_obs = 0;
    for (int v = 0; v < bs * bs * bs; ++v) {
      const Eigen::Vector3i local(v % bs, (v / bs) % bs, v / (bs * bs));
      const Eigen::Vector3i fine = b.index * bs + local;
      const uint8_t s = b.states[v];
      uint16_t obs = 0;
      if (s == uint8_t(VoxelStateCode::kOccupied)) obs = b.observations[next_obs++];
      if ((fine.array() >= g.dims_vox.array()).any() || s == 0) continue;
      const Eigen::Vector3i c = fine / factor;
      const size_t i = c.x() + size_t(d.x()) * (c.y() + size_t(d.y()) * c.z());
      if (s == uint8_t(VoxelStateCode::kOccupied)) {
        state[i] = s;
        count[i] = std::max(count[i], obs);
      } else if (state[i] == 0) {
        state[i] = s;
      }
    }
  }
  const Eigen::Vector3i nb = out.geometry.BlockDims();
  for (int bz = 0; bz < nb.z(); ++bz) {
    for (int by = 0; by < nb.y(); ++by) {
      for (int bx = 0; bx < nb.x(); ++bx) {
        SnapshotBlock b;
        b.index = {bx, by, bz};
        b.states.assign(bs * bs * bs, 0);
        bool any = false;
        for (int v = 0; v < bs * bs * bs; ++v) {
          const Eigen::Vector3i c = b.index * bs + Eigen::Vector3i(v % bs, (v / bs) % bs, v / (bs * bs));
          if ((c.array() >= d.array()).any()) continue;
          const size_t i = c.x() + size_t(d.x()) * (c.y() + size_t(d.y()) * c.z());
          b.states[v] = state[i];
          any |= state[i] != 0;
          if (state[i] == uint8_t(VoxelStateCode::kOccupied)) b.observations.push_back(count[i]);
        }
        if (any) out.blocks.push_back(std::move(b));
      }
    }
  }
  return out;
}

// The snapshot with its payload inflated, as the snapshot and plan_request
// harnesses take it.
v1::VoxelMapSnapshot Unsealed(v1::VoxelMapSnapshot s) {
  if (!fuzz::UnsealSnapshot(&s)) std::fprintf(stderr, "a snapshot does not inflate\n");
  return s;
}

v1::PointCloud Smaller(const v1::PointCloud& cloud, size_t n) {
  absl::StatusOr<PointCloud3f> c = FromProto(cloud, "cloud");
  if (!c.ok()) return cloud;
  return ToProto(Downsample(*c, n, 1));
}

SnapshotContent SmallMap() {
  // A 3.2 x 3.2 x 1.6 m grid at 0.1 m: free space over an observed floor, as
  // tests/support/requests.cc builds it, with a wall on one side.
  SnapshotContent c;
  c.geometry.origin_m = {-1.6, -1.6, 0.0};
  c.geometry.resolution_m = 0.1;
  c.geometry.dims_vox = {32, 32, 16};
  c.geometry.block_size_vox = 8;
  c.map_version = 3;
  c.distinct_view_distance_m = 0.5;
  c.distinct_view_angle_rad = 0.26;
  for (int bz = 0; bz < 2; ++bz) {
    for (int by = 0; by < 4; ++by) {
      for (int bx = 0; bx < 4; ++bx) {
        SnapshotBlock b;
        b.index = {bx, by, bz};
        b.states.assign(512, uint8_t(VoxelStateCode::kFree));
        for (int v = 0; v < 512; ++v) {
          const int x = bx * 8 + v % 8, z = bz * 8 + v / 64;
          if (z == 0 || x == 24) {
            b.states[v] = uint8_t(VoxelStateCode::kOccupied);
            b.observations.push_back(uint16_t(v % 3));
          }
        }
        c.blocks.push_back(std::move(b));
      }
    }
  }
  return c;
}

v1::PlanRequest SmallPlanRequest() {
  v1::PlanRequest r;
  r.set_drone_id("drone-1");
  r.set_request_id("seed");
  *r.mutable_map() = Unsealed(EncodeSnapshot(SmallMap()).value());
  PointCloud3f surface;
  for (int i = 0; i < 24; ++i) {
    for (int k = 0; k < 12; ++k) {
      surface.points_m.emplace_back(0.8f, -1.2f + 0.1f * i, 0.1f + 0.1f * k);
      surface.normals.emplace_back(-1.0f, 0.0f, 0.0f);
    }
  }
  *r.mutable_predicted_surface() = ToProto(surface);
  r.mutable_pose()->mutable_position_m()->set_x(-0.8);
  r.mutable_pose()->mutable_position_m()->set_z(0.8);
  *r.mutable_config() = DefaultMissionConfig();
  r.set_mode(v1::PLAN_MODE_COVERAGE);
  r.set_time_s(3.0);
  return r;
}

void FromRecording(const std::string& path, int index) {
  auto reader = RecordedMissionReader::Open(path);
  if (!reader.ok()) {
    std::fprintf(stderr, "%s\n", reader.status().ToString().c_str());
    return;
  }
  std::vector<v1::RecordedPlanningCycle> cycles;
  v1::RecordedPlanningCycle cycle;
  while (true) {
    absl::StatusOr<bool> more = (*reader)->Next(&cycle);
    if (!more.ok() || !*more) break;
    cycles.push_back(cycle);
  }
  if (cycles.empty()) return;
  const std::string tag = "rec" + std::to_string(index);
  v1::RecordedPlanningCycle small_cycle;
  for (size_t k : {size_t{0}, cycles.size() / 2}) {
    const v1::RecordedPlanningCycle& c = cycles[k];
    const std::string name = tag + "_cycle" + std::to_string(c.cycle());
    if (c.has_predict_request()) {
      v1::PredictRequest p = c.predict_request();
      *p.mutable_partial_surface() = Smaller(p.partial_surface(), 512);
      Put("predict_request", name, p.SerializeAsString());
    }
    v1::PlanRequest r = c.plan_request();
    absl::StatusOr<SnapshotContent> map = DecodeSnapshot(r.map());
    if (!map.ok()) continue;
    const v1::VoxelMapSnapshot coarse = EncodeSnapshot(Coarsen(*map, 4)).value();
    Put("snapshot_raw", name + "_coarse4", coarse.SerializeAsString());
    Put("snapshot", name + "_coarse4", Unsealed(coarse).SerializeAsString());
    *r.mutable_map() = Unsealed(coarse);
    if (r.has_predicted_surface()) *r.mutable_predicted_surface() = Smaller(r.predicted_surface(), 256);
    Put("plan_request", name + "_coarse4", r.SerializeAsString());
    if (k != 0 && index == 0 && r.has_predicted_surface()) {
      // Issue 15's reduced crash: one predicted point moved far out (finite;
      // now refused by the world limit), at -4.58e11 m and at -1e6 m.
      for (const auto& [tag_x, x] : {std::pair<const char*, float>{"4.58e11", -4.58e11f}, {"1e6", -1.0e6f}}) {
        v1::PlanRequest far = r;
        std::string* bytes = far.mutable_predicted_surface()->mutable_xyz_f32le();
        std::memcpy(bytes->data(), &x, sizeof(x));
        Put("../regressions/plan_request", std::string("issue15_predicted_point_at_minus_") + tag_x,
            far.SerializeAsString());
      }
    }
    if (k == 0) {
      small_cycle = c;
      *small_cycle.mutable_plan_request()->mutable_map() = coarse;
      if (r.has_predicted_surface()) *small_cycle.mutable_plan_request()->mutable_predicted_surface() = r.predicted_surface();
      small_cycle.clear_plan_response();
      small_cycle.clear_predict_response();
      if (small_cycle.has_predict_request()) {
        *small_cycle.mutable_predict_request()->mutable_partial_surface() =
            Smaller(c.predict_request().partial_surface(), 64);
      }
    }
  }
  // A two-cycle recording of that first cycle.
  const std::string tmp = fuzz::ScratchDir() + "/seed.prmission";
  {
    auto writer = RecordedMissionWriter::Create(tmp, (*reader)->header());
    if (!writer.ok()) return;
    (void)(*writer)->Append(small_cycle);
    small_cycle.set_cycle(1);
    (void)(*writer)->Append(small_cycle);
    (void)(*writer)->Close();
  }
  Put("recorded_mission", tag, ReadAll(tmp));
}

void Synthetic() {
  const v1::VoxelMapSnapshot small = EncodeSnapshot(SmallMap()).value();
  Put("snapshot_raw", "small", small.SerializeAsString());
  Put("snapshot", "small", Unsealed(small).SerializeAsString());
  Put("plan_request", "small", SmallPlanRequest().SerializeAsString());

  v1::PredictRequest p;
  p.set_drone_id("drone-1");
  PointCloud3f box;
  for (int i = 0; i < 300; ++i) {
    const float a = 0.37f * i;
    box.points_m.emplace_back(3.0f * std::cos(a), 2.0f * std::sin(a), 0.02f * i);
  }
  *p.mutable_partial_surface() = ToProto(box);
  p.mutable_pose()->mutable_position_m()->set_z(2.0);
  Put("predict_request", "ring", p.SerializeAsString());

  // Recorded mission: a header only.
  {
    const std::string tmp = fuzz::ScratchDir() + "/header.prmission";
    v1::RecordedMissionHeader h;
    h.set_format_version(1);
    h.set_drone_id("drone-1");
    h.set_scene("box_house");
    *h.mutable_config() = DefaultMissionConfig();
    auto writer = RecordedMissionWriter::Create(tmp, h);
    if (writer.ok()) (void)(*writer)->Close();
    Put("recorded_mission", "header_only", ReadAll(tmp));
  }

  std::string text;
  google::protobuf::TextFormat::PrintToString(DefaultMissionConfig(), &text);
  Put("mission_config", "default", text);
  Put("mission_config", "partial",
      "# a few overrides\nflight_bounds { min_m { x: -20 y: -20 z: 0 } max_m { x: 20 y: 20 z: 15 } }\n"
      "limits { max_velocity_mps: 1.2 }\n");

  const std::string cube_v = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1\n";
  Put("mesh_obj", "cube",
      "# cube\no cube\n" + cube_v +
          "vt 0 0\nvn 0 0 1\nusemtl wall\nf 1 2 3 4\nf 5/1 6/1 7/1 8/1\nusemtl roof\nf 1//1 2//1 6//1 5//1\n"
          "usemtl glass_custom\nf -8 -7 -3\nf 2/1/1 3/1/1 7/1/1 6/1/1\nf 4 1 5 8\n");
  Put("mesh_ply", "cube_ascii",
      "ply\nformat ascii 1.0\ncomment cube\nelement vertex 8\nproperty float x\nproperty float y\nproperty float z\n"
      "element face 6\nproperty list uchar int vertex_indices\nproperty ushort material\nend_header\n"
      "0 0 0\n1 0 0\n1 1 0\n0 1 0\n0 0 1\n1 0 1\n1 1 1\n0 1 1\n"
      "4 0 1 2 3 0\n4 4 5 6 7 1\n4 0 1 5 4 0\n4 1 2 6 5 0\n4 2 3 7 6 2\n4 3 0 4 7 0\n");
  {
    std::string ply =
        "ply\nformat binary_little_endian 1.0\nelement vertex 4\nproperty double x\nproperty double y\n"
        "property double z\nproperty uchar red\nelement face 2\nproperty list uchar uint vertex_indices\nend_header\n";
    const double v[4][3] = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 1}};
    for (const auto& p : v) {
      ply.append(reinterpret_cast<const char*>(p), sizeof(p));
      ply.push_back(char(200));
    }
    const uint32_t f[2][3] = {{0, 1, 2}, {0, 2, 3}};
    for (const auto& t : f) {
      ply.push_back(char(3));
      ply.append(reinterpret_cast<const char*>(t), sizeof(t));
    }
    Put("mesh_ply", "binary", ply);
  }

  PointCloud3f cloud;
  for (int i = 0; i < 40; ++i) {
    cloud.points_m.emplace_back(0.1f * i, 0.05f * i, 1.0f);
    cloud.normals.emplace_back(0.0f, 0.0f, 1.0f);
  }
  const std::string ply = fuzz::ScratchDir() + "/c.ply", pcd = fuzz::ScratchDir() + "/c.pcd";
  if (WritePly(ply, cloud).ok()) Put("point_cloud", "normals_ply", std::string(1, '\0') + ReadAll(ply));
  if (WritePcd(pcd, cloud).ok()) Put("point_cloud", "normals_pcd", std::string(1, '\1') + ReadAll(pcd));
  Put("point_cloud", "ascii_pcd",
      std::string(1, '\1') +
          "# .PCD v0.7\nVERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 3\nHEIGHT 1\n"
          "VIEWPOINT 0 0 0 1 0 0 0\nPOINTS 3\nDATA ascii\n0 0 0\n1 0 0\n0 1 2.5\n");
  Put("point_cloud", "ascii_ply",
      std::string(1, '\0') +
          "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
          "end_header\n0 0 0\n1 0 0\n0 1 2.5\n");

  Put("tsplib", "full_matrix",
      "NAME: seed5\nTYPE: ATSP\nCOMMENT: 5 nodes\nDIMENSION: 5\nEDGE_WEIGHT_TYPE: EXPLICIT\n"
      "EDGE_WEIGHT_FORMAT: FULL_MATRIX\nEDGE_WEIGHT_SECTION\n"
      "9999 3 5 48 48\n3 9999 3 48 48\n5 3 9999 72 72\n48 48 74 9999 0\n48 48 74 0 9999\nEOF\n");
  Put("tsplib", "one_line",
      "NAME : tiny\nTYPE : ATSP\nDIMENSION : 3\nEDGE_WEIGHT_TYPE : EXPLICIT\nEDGE_WEIGHT_FORMAT : FULL_MATRIX\n"
      "EDGE_WEIGHT_SECTION\n0 1 2 3 0 4 5 6 0\nEOF\n");

  Put("colmap", "two_images",
      "# Camera list with one line of data per camera:\n#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]\n"
      "1 PINHOLE 1280 720 762.7 762.7 640 360\n2 SIMPLE_RADIAL 640 480 500 320 240 0.01\n%%images.txt\n"
      "# Image list with two lines of data per image:\n"
      "1 1 0 0 0 0.5 -1 2 1 img_0000.png\n\n"
      "2 0.7071067811865476 0 0.7071067811865476 0 1 0 0 2 img_0001.png\n100.5 200.25 -1\n");
}

}  // namespace
}  // namespace predrecon

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: %s OUT_DIR [RECORDING.prmission ...]\n", argv[0]);
    return 2;
  }
  predrecon::out_dir = argv[1];
  predrecon::Synthetic();
  for (int i = 2; i < argc; ++i) predrecon::FromRecording(argv[i], i - 2);
  return 0;
}
