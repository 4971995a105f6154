// SPDX-License-Identifier: BSD-3-Clause
// Counting replacements of the global allocation functions (see the header).
#include "alloc_counter.hpp"

#include <atomic>
#include <cstdlib>
#include <new>

namespace {
std::atomic<std::int64_t> g_allocations{0};
inline void bump() { g_allocations.fetch_add(1, std::memory_order_relaxed); }
}  // namespace

#if defined(__SANITIZE_ADDRESS__)
#define SQPOSE_COUNT_MALLOC 0
#else
#define SQPOSE_COUNT_MALLOC 1
#endif

#if SQPOSE_COUNT_MALLOC
// glibc's real allocator entry points.
extern "C" void* __libc_malloc(std::size_t);
extern "C" void* __libc_calloc(std::size_t, std::size_t);
extern "C" void* __libc_realloc(void*, std::size_t);
extern "C" void* __libc_memalign(std::size_t, std::size_t);
extern "C" void __libc_free(void*);

extern "C" void* malloc(std::size_t n) {
  bump();
  return __libc_malloc(n);
}
extern "C" void* calloc(std::size_t c, std::size_t n) {
  bump();
  return __libc_calloc(c, n);
}
extern "C" void* realloc(void* p, std::size_t n) {
  bump();
  return __libc_realloc(p, n);
}
extern "C" void* aligned_alloc(std::size_t a, std::size_t n) {
  bump();
  return __libc_memalign(a, n);
}
extern "C" int posix_memalign(void** out, std::size_t a, std::size_t n) {
  bump();
  void* p = __libc_memalign(a, n);
  if (!p) return 12;  // ENOMEM
  *out = p;
  return 0;
}
extern "C" void free(void* p) { __libc_free(p); }
#define SQPOSE_RAW_ALLOC(n) __libc_malloc(n)
#define SQPOSE_RAW_ALIGNED(a, n) __libc_memalign(a, n)
#define SQPOSE_RAW_FREE(p) __libc_free(p)
#else
#define SQPOSE_RAW_ALLOC(n) std::malloc(n)
#define SQPOSE_RAW_ALIGNED(a, n) std::aligned_alloc(a, ((n) + (a) - 1) / (a) * (a))
#define SQPOSE_RAW_FREE(p) std::free(p)
#endif

namespace sqpose::test {
std::int64_t allocations_so_far() { return g_allocations.load(std::memory_order_relaxed); }
bool counts_malloc() { return SQPOSE_COUNT_MALLOC != 0; }
}  // namespace sqpose::test

// Under SQPOSE_COUNT_MALLOC the raw calls below are not counted again (they bypass malloc).
void* operator new(std::size_t n) {
  bump();
  if (void* p = SQPOSE_RAW_ALLOC(n ? n : 1)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t n) { return operator new(n); }
void* operator new(std::size_t n, const std::nothrow_t&) noexcept {
  bump();
  return SQPOSE_RAW_ALLOC(n ? n : 1);
}
void* operator new[](std::size_t n, const std::nothrow_t& t) noexcept { return operator new(n, t); }
void* operator new(std::size_t n, std::align_val_t a) {
  bump();
  if (void* p = SQPOSE_RAW_ALIGNED(static_cast<std::size_t>(a), n ? n : 1)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t n, std::align_val_t a) { return operator new(n, a); }
void operator delete(void* p) noexcept { SQPOSE_RAW_FREE(p); }
void operator delete[](void* p) noexcept { SQPOSE_RAW_FREE(p); }
void operator delete(void* p, std::size_t) noexcept { SQPOSE_RAW_FREE(p); }
void operator delete[](void* p, std::size_t) noexcept { SQPOSE_RAW_FREE(p); }
void operator delete(void* p, std::align_val_t) noexcept { SQPOSE_RAW_FREE(p); }
void operator delete[](void* p, std::align_val_t) noexcept { SQPOSE_RAW_FREE(p); }
void operator delete(void* p, std::size_t, std::align_val_t) noexcept { SQPOSE_RAW_FREE(p); }
void operator delete[](void* p, std::size_t, std::align_val_t) noexcept { SQPOSE_RAW_FREE(p); }
