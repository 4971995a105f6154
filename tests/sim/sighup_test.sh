#!/bin/sh
# SPDX-License-Identifier: BSD-3-Clause
# The configuration is read once at start-up: replacing the file and sending SIGHUP changes
# nothing (the daemon logs that it reloads nothing and keeps answering), SIGTERM stops it
# cleanly. Runs `sqposed-sim --soak` (the daemon's signal handling, firmware_app's
# signals.hpp, the same as the board loop's).
# Usage: sighup_test.sh SQPOSED_SIM
bin=$1
dir=$(mktemp -d /tmp/sqpose-hup-XXXXXX)
trap 'kill -9 $pid 2>/dev/null; rm -rf "$dir"' EXIT
conf=$dir/sqposed.conf
printf '[can]\nbase_id = 0x680\n' > "$conf"
"$bin" --config "$conf" --soak 100000000 > "$dir/out" 2> "$dir/err" &
pid=$!
wait_for() {  # FILE PATTERN: up to 120 s (a loaded host), behaviour not timing
  i=0
  while ! grep -q "$2" "$1"; do
    kill -0 $pid 2>/dev/null || { echo "sqposed-sim exited early"; cat "$dir/out" "$dir/err"; exit 1; }
    i=$((i + 1)); [ $i -le 1200 ] || { echo "timed out waiting for: $2"; exit 1; }
    sleep 0.1
  done
}
wait_for "$dir/out" "soak: running"
printf '[can]\nbase_id = 0x300\n' > "$conf.new" && mv "$conf.new" "$conf"
kill -HUP $pid
wait_for "$dir/err" "SIGHUP: the configuration"
kill -0 $pid || { echo "sqposed-sim died on SIGHUP"; exit 1; }
kill -TERM $pid
wait $pid
rc=$?
cat "$dir/out"
[ $rc -eq 0 ] || { echo "exit $rc after SIGTERM"; cat "$dir/err"; exit 1; }
grep -q "soak stopped: .* 0 lost, .* 0 wrong" "$dir/out" || { echo "requests lost or wrong after the SIGHUP"; exit 1; }
echo "ok: SIGHUP reloaded nothing, requests kept being answered, SIGTERM stopped it"
