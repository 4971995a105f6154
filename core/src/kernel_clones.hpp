// SPDX-License-Identifier: BSD-3-Clause
// SQPOSE_KERNEL_CLONES: the per-point passes are compiled twice on x86-64 (baseline SSE2
// and AVX2, picked at load time by the dynamic loader): the same operations in the same
// order (no FMA contraction in ISO C++ mode), so results are identical and AVX2 only
// widens the vectors. Other targets, clang and sanitizer builds get one baseline build.
#pragma once

#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__) && !defined(__SANITIZE_ADDRESS__)
#define SQPOSE_KERNEL_CLONES __attribute__((target_clones("avx2", "default")))
#else
#define SQPOSE_KERNEL_CLONES
#endif
