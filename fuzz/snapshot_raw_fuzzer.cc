// Fuzz target "snapshot_raw": a VoxelMapSnapshot as it arrives on the wire
// (serialized bytes, deflated payload, CRC as sent) through the header checks
// and DecodeSnapshot. Most mutations stop at the CRC; this target covers the
// protobuf parse, the header and CRC checks and zlib on whatever arrives.
#include "core/snapshot_codec.h"
#include "core/validation.h"
#include "fuzz/fuzz_support.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  predrecon::fuzz::QuietProtobuf();
  predrecon::v1::VoxelMapSnapshot snapshot;
  if (!snapshot.ParseFromArray(data, static_cast<int>(size))) return 0;
  (void)predrecon::ValidateSnapshotHeader(snapshot, "map");
  (void)predrecon::DecodeSnapshot(snapshot, "map");
  return 0;
}
