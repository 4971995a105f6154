#!/bin/sh
# ctest system.<scenario>: prints what the guest reported for one scenario (split out by
# run-vm.sh, the system.vm fixture) and fails unless it ran and passed. Google Test
# scenarios must also have run tests and skipped none. With "-- COMMAND...", COMMAND then
# judges the scenario's files on the host (the daemon scenarios' CAN traffic).
#   check-scenario.sh OUT NAME [-- COMMAND...]
out=$1; name=$2; shift 2
[ "${1:-}" = "--" ] && shift
log="$out/$name.log"
if [ "$name" = guest_finished ]; then  # the guest ran to its end (no hang, panic, watchdog)
  cat "$out/vm.verdict" 2>/dev/null || { echo "system.guest_finished: FAIL: system.vm left no verdict"; exit 1; }
  grep -q '^finished' "$out/vm.verdict" || { echo "system.guest_finished: FAIL"; exit 1; }
  echo "system.guest_finished: PASS"
  exit 0
fi
if [ ! -f "$out/$name.rc" ]; then
  echo "system.$name: FAIL: the guest did not report this scenario (see $out/console.log and $out/results.log;"
  echo "did system.vm run? with SQPOSE_SYSTEM_ONLY set, only the scenarios named run)"
  [ -f "$out/vm.verdict" ] && echo "the guest: $(cat "$out/vm.verdict")"
  [ -f "$log" ] && cat "$log"
  exit 1
fi
cat "$log"
rc=$(cat "$out/$name.rc")
if [ "$rc" != 0 ]; then
  echo "system.$name: FAIL: the scenario exited with status $rc in the guest"
  exit 1
fi
if grep -q '^\[==========\] Running' "$log"; then
  grep -qE '^\[  PASSED  \] [1-9][0-9]* test' "$log" || { echo "system.$name: FAIL: no test passed"; exit 1; }
  if grep -qE '^\[  (SKIPPED|FAILED)  \]' "$log"; then echo "system.$name: FAIL: tests skipped or failed"; exit 1; fi
fi
if [ $# -gt 0 ]; then
  "$@" || { echo "system.$name: FAIL: the host-side check failed"; exit 1; }
fi
echo "system.$name: PASS"
