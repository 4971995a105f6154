# SPDX-License-Identifier: BSD-3-Clause
# Project-wide compile options, in one place.

if(SQPOSE_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer
                      -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

# Warnings for the project's own targets (not for third-party code).
function(sqpose_warnings target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic -Wshadow
                         -Wnon-virtual-dtor -Wcast-align -Woverloaded-virtual)
endfunction()

# The math kernels of core/: -fno-math-errno and -fno-trapping-math let g++ vectorise
# the per-point loops (core/math/fast_math.hpp has branch-free exp/log, no libmvec).
# No reassociation and no finite-math: results stay deterministic and NaN checks work.
set(SQPOSE_KERNEL_FLAGS -fno-math-errno -fno-trapping-math
    CACHE STRING "Extra flags for the per-point numeric kernels of core/")
