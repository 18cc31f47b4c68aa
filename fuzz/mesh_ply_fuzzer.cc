// Fuzz target "mesh_ply": the PLY mesh loader of the simulator
// (sim/mesh.h, LoadPly) on an arbitrary file; what it loads must pass
// TriangleMesh::Validate (checked). The loader takes a path, so the input is
// written to a scratch file first.
#include <cstdio>
#include <cstdlib>

#include "fuzz/fuzz_support.h"
#include "sim/mesh.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path = predrecon::fuzz::WriteScratch("mesh.ply", data, size);
  absl::StatusOr<predrecon::sim::TriangleMesh> mesh = predrecon::sim::LoadPly(path);
  if (!mesh.ok()) return 0;
  if (absl::Status s = mesh->Validate(); !s.ok()) {
    std::fprintf(stderr, "LoadPly returned an invalid mesh: %s\n", s.ToString().c_str());
    std::abort();
  }
  return 0;
}
