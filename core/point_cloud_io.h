// Point clouds to and from files (written through PCL's I/O, read by our own
// strict reader: PCL's readers crash on malformed headers), and the
// down-sampling of a map's surface to the SPM's N_C points.
#pragma once

#include <cstdint>
#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/geometry.h"

namespace predrecon {

// Binary PLY / PCD with x, y, z (and normal_x/y/z when the cloud has normals).
absl::Status WritePly(const std::string& path, const PointCloud3f& cloud);
absl::Status WritePcd(const std::string& path, const PointCloud3f& cloud);
// Reads x, y, z (and normals when nx/ny/nz or normal_x/y/z are all there)
// from a .ply (ascii or binary_little_endian; the vertex element) or .pcd
// (DATA ascii or binary; binary_compressed is not read) file. Errors:
// NOT_FOUND for a missing file; INVALID_ARGUMENT, naming the file and the
// problem, for another extension or a malformed, inconsistent or truncated file.
absl::StatusOr<PointCloud3f> ReadPointCloud(const std::string& path);

// Exactly min(n, size) points chosen uniformly without replacement,
// deterministic from `seed`, in their original order (normals follow).
PointCloud3f Downsample(const PointCloud3f& cloud, std::size_t n, uint64_t seed = 0);

}  // namespace predrecon
