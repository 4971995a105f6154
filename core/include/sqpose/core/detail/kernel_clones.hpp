// SPDX-License-Identifier: BSD-3-Clause
// SQPOSE_KERNEL_CLONES: the per-point passes are compiled twice on x86-64 (baseline SSE2
// and AVX2, picked at load time by the dynamic loader): the same operations in the same
// order (g++ does not contract to FMA on x86-64 in ISO C++ mode, and neither clone has
// FMA), so results are identical and AVX2 only widens the vectors. Other targets, clang
// and sanitizer builds get one baseline build (aarch64 g++ does fuse a * b + c: results
// there differ from x86-64's in the last bits). g++ falls back to scalar code silently;
// the test build.kernel_clones_are_vectorised (tests/core/check_vectorised.sh) fails when
// an AVX2 clone uses no 256-bit register.
#pragma once

#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__) && !defined(__SANITIZE_ADDRESS__)
#define SQPOSE_KERNEL_CLONES __attribute__((target_clones("avx2", "default")))
#else
#define SQPOSE_KERNEL_CLONES
#endif
