#!/bin/sh
# SPDX-License-Identifier: BSD-3-Clause
# check_vectorised.sh OBJDUMP LIBRARY...: every AVX2 clone of the per-point kernels
# (SQPOSE_KERNEL_CLONES, core/include/sqpose/core/detail/kernel_clones.hpp) in the
# libraries uses the 256-bit registers, i.e. g++ vectorised its loop. The scalar fallback
# is silent: a source change can lose a loop's vectorisation with every result unchanged.
# A coarse check: it fails when a clone has no ymm register at all (or when there are no
# clones), not when only part of a clone is scalar.
set -eu
objdump=$1
shift
status=0
for lib in "$@"; do
  out=$("$objdump" -d --no-show-raw-insn "$lib" | awk '
    /^[0-9a-f]+ <.*>:$/ {
      name = ""
      # Each function clone: "<symbol.avx2>:" (its ".avx2.cold" part holds no loop).
      if ($2 ~ /\.avx2>:$/) { name = $2; clones++; ymm[name] = 0 }
      next
    }
    name != "" && /ymm/ { ymm[name]++ }
    END {
      for (f in ymm) if (ymm[f] == 0) print "scalar: " f
      print "clones: " clones + 0
    }')
  clones=$(printf '%s\n' "$out" | sed -n 's/^clones: //p')
  scalar=$(printf '%s\n' "$out" | grep '^scalar: ' || true)
  if [ "$clones" -eq 0 ]; then
    echo "$lib: no AVX2 clones found (SQPOSE_KERNEL_CLONES not applied?)"
    status=1
  elif [ -n "$scalar" ]; then
    echo "$lib: AVX2 clones without a 256-bit register (their loops were not vectorised;"
    echo "  g++ -fopt-info-vec-missed on their file says why):"
    printf '%s\n' "$scalar" | sed 's/^scalar: /  /'
    status=1
  else
    echo "$lib: $clones AVX2 clones, every one vectorised"
  fi
done
exit $status
