#!/bin/sh
# /init of the system-test guest (tests/system/run-vm.sh builds the initramfs around it).
# Loads the drivers each scenario needs, runs it under a time limit and reports on the
# second serial port (/dev/ttyS1):
#   === BEGIN <scenario>   its output   === END <scenario> rc=<exit status> seconds=<s>
#   === FILE <name>  a file's lines  === ENDFILE      (candump logs for the host checks)
# A guest watchdog powers off after sqpose.watchdog seconds; the last act is a write to
# qemu's isa-debug-exit port, so qemu's exit status says whether the guest got to the end.
export PATH=/bin:/sbin:/usr/bin:/usr/sbin GTEST_COLOR=no
# Note: busybox's shell runs its own applets before PATH (busybox-static is built that way):
# iproute2's tc and ip are called by their full paths where busybox's would not do.
mount -t proc proc /proc
mount -t sysfs sys /sys
mount -t devtmpfs dev /dev
mount -t tmpfs tmp /tmp
mount -t tmpfs run /run
exec 3>/dev/ttyS1
. /scenarios.sh   # say, up, putfile, the set-up functions, daemon_can, daemon_kinect
param() { tr ' ' '\n' < /proc/cmdline | sed -n "s/^$1=//p"; }
ONLY=$(param sqpose.only)
WATCHDOG=$(param sqpose.watchdog)
say "=== GUEST init at uptime $(up) s, kernel $(uname -r), scenarios: ${ONLY:-all}"
(sleep "${WATCHDOG:-500}"; say "=== GUEST watchdog: not finished after ${WATCHDOG:-500} s"; poweroff -f) &

wanted() { [ "${ONLY:-all}" = all ] || echo ",$ONLY," | grep -q ",$1,"; }
begin() { say "=== BEGIN $1"; T0=$(up); }
end() { say "=== END $1 rc=$2 seconds=$(awk -v a="$T0" -v b="$(up)" 'BEGIN { printf "%.1f", b - a }')"; }
run() {  # run <scenario> <seconds> <command...>: output and status to the report
  name=$1; secs=$2; shift 2
  begin "$name"
  timeout "$secs" "$@" >&3 2>&3
  rc=$?
  [ $rc -eq 143 ] && say "(killed after $secs s)"
  end "$name" $rc
}

if wanted can; then
  if can_setup; then run can 180 sqpose_system_can_tests
  else begin can; say "vcan0 could not be set up"; end can 1; fi
fi
if wanted v4l2; then
  if modprobe vivid n_devs=1 node_types=0x1; then
    i=0; while [ ! -e /dev/video0 ] && [ $i -lt 50 ]; do usleep 100000; i=$((i + 1)); done
    v4l2-ctl -d /dev/video0 --info >&3 2>&3
    run v4l2 240 sqpose_system_v4l2_tests
  else begin v4l2; say "modprobe vivid failed"; end v4l2 1; fi
fi
if wanted gpio; then
  if gpio_setup; then run gpio 120 sqpose_system_gpio_tests
  else begin gpio; say "gpio-sim could not be set up"; dmesg | tail -5 >&3; end gpio 1; fi
fi
if wanted kinect; then
  export SQPOSE_SCENE_DEPTH=/data/depth_m.f32
  if usb_setup; then run kinect 240 sqpose_system_kinect_tests
  else begin kinect; say "vhci-hcd could not be loaded"; end kinect 1; fi
fi
# The daemon scenarios are shell functions: run each in its own shell, under a time limit.
# (killall: whatever a scenario cut short left running, in this guest only)
if wanted daemon_can; then
  run daemon_can 180 sh -c '. /scenarios.sh; daemon_can'
  killall sqposed candump 2>/dev/null
fi
if wanted daemon_kinect; then
  run daemon_kinect 300 sh -c '. /scenarios.sh; daemon_kinect'
  killall sqposed candump sqpose-usbip-kinect 2>/dev/null
fi

say "=== GUEST done at uptime $(up) s"
dmesg | grep -iE 'warn|bug|oops|taint' | head -20 > /tmp/dmesg.txt
putfile dmesg /tmp/dmesg.txt
sync
printf '\000' | dd of=/dev/port bs=1 seek=244 count=1 2>/dev/null   # isa-debug-exit: qemu exits 1
poweroff -f
