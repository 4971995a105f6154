// SPDX-License-Identifier: BSD-3-Clause
// Counts heap allocations: linking sqpose_alloc_counter replaces the global operator new
// (every form) and, outside sanitizer builds, malloc/calloc/realloc/aligned_alloc/
// posix_memalign, with counting versions. Tests wrap a hot call in an AllocationScope
// and expect zero.
#pragma once

#include <cstdint>

namespace sqpose::test {

/// Allocations made by any thread since program start.
std::int64_t allocations_so_far();
/// True when malloc itself is counted (false under ASan, which owns malloc).
bool counts_malloc();

/// Allocations between construction and count().
class AllocationScope {
 public:
  AllocationScope() : start_(allocations_so_far()) {}
  std::int64_t count() const { return allocations_so_far() - start_; }

 private:
  std::int64_t start_;
};

}  // namespace sqpose::test
