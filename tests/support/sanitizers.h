// Tests under a sanitizer build (`make test-asan` / `make test-tsan`:
// PREDRECON_SANITIZER_BUILD) run 5-20 times slower. Deadlines a test gives a
// planner call scale by kSanitizerSlowdown; the few whole missions of the
// real planner that would outlast ctest's timeout there skip themselves
// (SKIP_IF_SANITIZED, unless PREDRECON_SANITIZE_ALL=1 is set): what they
// exercise runs under the sanitizers in the planner's and the client's own
// tests.
#pragma once

#include <cstdlib>
#include <cstring>

#include <gtest/gtest.h>

namespace predrecon::testing {

#ifdef PREDRECON_SANITIZER_BUILD
inline constexpr int kSanitizerSlowdown = 10;
inline constexpr bool kSanitized = true;
#else
inline constexpr int kSanitizerSlowdown = 1;
inline constexpr bool kSanitized = false;
#endif

}  // namespace predrecon::testing

#define SKIP_IF_SANITIZED()                                                                      \
  do {                                                                                           \
    const char* all = std::getenv("PREDRECON_SANITIZE_ALL");                                     \
    if (::predrecon::testing::kSanitized && (all == nullptr || std::strcmp(all, "1") != 0)) {     \
      GTEST_SKIP() << "a whole mission of the real planner: minutes here, hours under a sanitizer"; \
    }                                                                                            \
  } while (false)

// protobuf 3.21's Map<std::string, Value> (the fields of google::protobuf::Struct, which the tests
// use to read JSON reports) crashes in code compiled with gcc 12's -fsanitize=thread, even filled
// and read on one thread (a SEGV in Map::InnerMap's bucket walk; Map<std::string, int> works).
// A test that reads a report through Struct skips those checks under TSan (placed after the run that
// wrote the report, so that run is still checked by TSan); the gcc and ASan builds check them.
#if defined(__SANITIZE_THREAD__)
#define SKIP_STRUCT_CHECKS_UNDER_TSAN() \
  GTEST_SKIP() << "protobuf 3.21's Map<string, Value> crashes under -fsanitize=thread"
#else
#define SKIP_STRUCT_CHECKS_UNDER_TSAN() \
  do {                                  \
  } while (false)
#endif
