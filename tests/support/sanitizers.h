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
