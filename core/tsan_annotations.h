// Happens-before edges that ThreadSanitizer cannot see by itself.
//
// gRPC core comes from Debian uninstrumented: when a call's callback runs on
// one of gRPC's threads, what the caller wrote before starting the call is
// ordered before the callback by gRPC's completion queues and atomics, which
// TSan does not see, so it reports the callback's reads as races. The caller
// marks the hand-over with TsanHandOff(object) before it starts the call, and
// the callback TsanReceive(object) first. Outside TSan builds both are empty.
#pragma once

#if defined(__SANITIZE_THREAD__)
#define PREDRECON_TSAN 1
#elif defined(__has_feature)
#if __has_feature(thread_sanitizer)
#define PREDRECON_TSAN 1
#endif
#endif

#ifdef PREDRECON_TSAN
extern "C" void __tsan_acquire(void* addr);
extern "C" void __tsan_release(void* addr);
#endif

namespace predrecon {

inline void TsanHandOff([[maybe_unused]] const void* object) {
#ifdef PREDRECON_TSAN
  __tsan_release(const_cast<void*>(object));
#endif
}

inline void TsanReceive([[maybe_unused]] const void* object) {
#ifdef PREDRECON_TSAN
  __tsan_acquire(const_cast<void*>(object));
#endif
}

}  // namespace predrecon
