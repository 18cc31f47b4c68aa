// Fuzz target "snapshot": the map snapshot codec (core/snapshot_codec.h) past
// its CRC. The input is a serialized VoxelMapSnapshot whose payload holds the
// raw (inflated) content; SealSnapshot deflates it and sets the CRC, so the
// mutations reach the header checks, the block index deltas, the voxel runs
// and the observation counts. A snapshot that decodes must encode again and
// decode to the same content (checked; a difference aborts).
#include <cstdlib>

#include "core/snapshot_codec.h"
#include "fuzz/fuzz_support.h"

namespace {

bool SameContent(const predrecon::SnapshotContent& a, const predrecon::SnapshotContent& b) {
  if (a.blocks.size() != b.blocks.size() || a.map_version != b.map_version) return false;
  if (a.geometry.dims_vox != b.geometry.dims_vox || a.geometry.block_size_vox != b.geometry.block_size_vox) return false;
  for (size_t i = 0; i < a.blocks.size(); ++i) {
    if (a.blocks[i].index != b.blocks[i].index || a.blocks[i].states != b.blocks[i].states ||
        a.blocks[i].observations != b.blocks[i].observations) {
      return false;
    }
  }
  return true;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  predrecon::fuzz::QuietProtobuf();
  predrecon::v1::VoxelMapSnapshot snapshot;
  if (!snapshot.ParseFromArray(data, static_cast<int>(size))) return 0;
  predrecon::fuzz::SealSnapshot(&snapshot);
  if (!predrecon::ValidateSnapshotHeader(snapshot, "map").ok()) return 0;
  absl::StatusOr<predrecon::SnapshotContent> content = predrecon::DecodeSnapshot(snapshot, "map");
  if (!content.ok()) return 0;
  absl::StatusOr<predrecon::v1::VoxelMapSnapshot> again = predrecon::EncodeSnapshot(*content);
  if (!again.ok()) {
    std::fprintf(stderr, "a decoded snapshot does not encode: %s\n", again.status().ToString().c_str());
    std::abort();
  }
  absl::StatusOr<predrecon::SnapshotContent> round = predrecon::DecodeSnapshot(*again, "map");
  if (!round.ok() || !SameContent(*content, *round)) {
    std::fprintf(stderr, "snapshot round trip differs\n");
    std::abort();
  }
  return 0;
}
