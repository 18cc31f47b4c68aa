// Helpers shared by the fuzz harnesses (fuzz/*_fuzzer.cc): the libFuzzer entry
// point's declaration, a per-process scratch folder for the readers whose API
// takes only paths, and the snapshot fix-up that lets mutated map content get
// past the CRC and zlib checks.
//
// Not thread-safe (libFuzzer calls a harness from one thread).
#pragma once

#include <unistd.h>
#include <zlib.h>

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

#include "google/protobuf/stubs/logging.h"
#include "predrecon/v1/map.pb.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size);

namespace predrecon::fuzz {

// A folder of this process's own (in /dev/shm when there, so that writing the
// input costs no disk I/O), removed at exit.
inline const std::string& ScratchDir() {
  // Never freed: the atexit handler runs after static destructors would.
  static const std::string* const dir = [] {
    std::string base = "/tmp";
    if (const char* t = std::getenv("TMPDIR"); t != nullptr && *t != '\0') base = t;
    if (std::filesystem::is_directory("/dev/shm")) base = "/dev/shm";
    auto* d = new std::string(base + "/predrecon-fuzz-" + std::to_string(::getpid()));
    std::filesystem::create_directories(*d);
    std::atexit([] {
      std::error_code ec;
      std::filesystem::remove_all(ScratchDir(), ec);
    });
    return d;
  }();
  return *dir;
}

// Silences protobuf's log (a line per invalid UTF-8 string the parser
// meets, which would fill the fuzz log and cost time). Call once, first.
inline void QuietProtobuf() {
  static const bool done = [] {
    google::protobuf::SetLogHandler([](google::protobuf::LogLevel, const char*, int, const std::string&) {});
    return true;
  }();
  (void)done;
}

// Writes `size` bytes to ScratchDir()/name and returns the path.
inline std::string WriteScratch(const std::string& name, const void* data, size_t size) {
  const std::string path = ScratchDir() + "/" + name;
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(static_cast<const char*>(data), static_cast<std::streamsize>(size));
  return path;
}

// The fuzzer mutates a snapshot whose `payload` holds the raw (inflated)
// content; this deflates it and sets payload_crc32 and raw_payload_bytes as an
// encoder would, so that every mutation of the content reaches the run and
// count decoding instead of stopping at the CRC. (A zero raw_payload_bytes or
// an empty payload stays as it is: those header checks are fuzzed too.)
inline void SealSnapshot(v1::VoxelMapSnapshot* snapshot) {
  const std::string raw = snapshot->payload();
  if (raw.empty()) return;
  uLongf packed_size = compressBound(raw.size());
  std::string packed(packed_size, '\0');
  if (compress2(reinterpret_cast<Bytef*>(packed.data()), &packed_size, reinterpret_cast<const Bytef*>(raw.data()),
                raw.size(), 1) != Z_OK) {
    return;
  }
  packed.resize(packed_size);
  snapshot->set_payload_crc32(crc32(0L, reinterpret_cast<const Bytef*>(packed.data()), packed.size()));
  if (snapshot->raw_payload_bytes() != 0) snapshot->set_raw_payload_bytes(raw.size());
  snapshot->set_payload(std::move(packed));
}

// The inverse, for seed inputs: the snapshot with its payload inflated.
// False when it does not inflate.
inline bool UnsealSnapshot(v1::VoxelMapSnapshot* snapshot) {
  std::string raw(snapshot->raw_payload_bytes(), '\0');
  uLongf raw_size = raw.size();
  if (uncompress(reinterpret_cast<Bytef*>(raw.data()), &raw_size,
                 reinterpret_cast<const Bytef*>(snapshot->payload().data()), snapshot->payload().size()) != Z_OK) {
    return false;
  }
  raw.resize(raw_size);
  snapshot->set_payload(std::move(raw));
  return true;
}

}  // namespace predrecon::fuzz
