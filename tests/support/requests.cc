#include "tests/support/requests.h"

#include "core/mission_config.h"
#include "core/proto_convert.h"

namespace predrecon::testing {

SnapshotContent SmallMapContent() {
  SnapshotContent c;
  c.geometry.origin_m = {-0.8, -0.8, 0.0};
  c.geometry.resolution_m = 0.1;
  c.geometry.dims_vox = {16, 16, 8};
  c.geometry.block_size_vox = 8;
  c.map_version = 7;
  c.distinct_view_distance_m = 0.5;
  c.distinct_view_angle_rad = 0.26;
  for (int bz = 0; bz < 1; ++bz) {
    for (int by = 0; by < 2; ++by) {
      for (int bx = 0; bx < 2; ++bx) {
        SnapshotBlock b;
        b.index = {bx, by, bz};
        b.states.assign(512, static_cast<uint8_t>(VoxelStateCode::kFree));
        for (int v = 0; v < 64; ++v) {  // z = 0 layer of the block
          b.states[v] = static_cast<uint8_t>(VoxelStateCode::kOccupied);
          b.observations.push_back(static_cast<uint16_t>(v % 4));
        }
        c.blocks.push_back(std::move(b));
      }
    }
  }
  return c;
}

v1::VoxelMapSnapshot SmallSnapshot() { return EncodeSnapshot(SmallMapContent()).value(); }

v1::PointCloud LineCloud(int n, bool with_normals) {
  PointCloud3f cloud;
  for (int i = 0; i < n; ++i) {
    cloud.points_m.emplace_back(0.1f * i, 1.0f, 2.0f);
    if (with_normals) cloud.normals.emplace_back(0.0f, 0.0f, 1.0f);
  }
  return ToProto(cloud);
}

v1::PredictRequest ValidPredictRequest() {
  v1::PredictRequest r;
  r.set_drone_id("drone-1");
  r.set_request_id("req-1");
  *r.mutable_partial_surface() = LineCloud(64);
  r.mutable_pose()->mutable_position_m()->set_z(3.0);
  r.mutable_pose()->set_yaw_rad(0.5);
  return r;
}

v1::PlanRequest ValidPlanRequest() {
  v1::PlanRequest r;
  r.set_drone_id("drone-1");
  r.set_request_id("req-2");
  *r.mutable_map() = SmallSnapshot();
  *r.mutable_predicted_surface() = LineCloud(32, /*with_normals=*/true);
  r.mutable_pose()->mutable_position_m()->set_x(1.0);
  r.mutable_pose()->mutable_position_m()->set_z(3.0);
  r.mutable_pose()->set_yaw_rad(4.0);  // not normalised: allowed, normalised on conversion
  r.mutable_last_global_direction()->set_x(1.0);
  *r.mutable_config() = DefaultMissionConfig();
  r.mutable_params()->set_alpha1(0.8);
  r.set_mode(v1::PLAN_MODE_COVERAGE);
  r.set_time_s(12.5);
  return r;
}

}  // namespace predrecon::testing
