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
say() { echo "$*" >&3; }
up() { cut -d' ' -f1 /proc/uptime; }
param() { tr ' ' '\n' < /proc/cmdline | sed -n "s/^$1=//p"; }
ONLY=$(param sqpose.only)
WATCHDOG=$(param sqpose.watchdog)
say "=== GUEST init at uptime $(up) s, kernel $(uname -r), scenarios: ${ONLY:-all}"
(sleep "${WATCHDOG:-500}"; say "=== GUEST watchdog: not finished after ${WATCHDOG:-500} s"; poweroff -f) &

wanted() { [ "${ONLY:-all}" = all ] || echo ",$ONLY," | grep -q ",$1,"; }
begin() { say "=== BEGIN $1"; T0=$(up); }
end() { say "=== END $1 rc=$2 seconds=$(awk -v a="$T0" -v b="$(up)" 'BEGIN { printf "%.1f", b - a }')"; }
putfile() {
  say "=== FILE $1"
  [ -f "$2" ] && cat "$2" >&3
  say "=== ENDFILE"
}
run() {  # run <scenario> <seconds> <command...>: output and status to the report
  name=$1; secs=$2; shift 2
  begin "$name"
  timeout "$secs" "$@" >&3 2>&3
  rc=$?
  [ $rc -eq 143 ] && say "(killed after $secs s)"
  end "$name" $rc
}

# ---- shared set-up, each done once ----
CAN_UP=0
can_setup() {
  [ $CAN_UP = 1 ] && return 0
  modprobe can && modprobe can-raw && modprobe vcan && ip link add dev vcan0 type vcan && ip link set vcan0 up \
    && CAN_UP=1
}
GPIO_UP=0
gpio_setup() {  # gpio-sim chip with the reference board's line names (see gpio_system_test.cpp)
  [ $GPIO_UP = 1 ] && return 0
  modprobe gpio-sim-oot || return 1
  mountpoint -q /sys/kernel/config || mount -t configfs none /sys/kernel/config || return 1
  C=/sys/kernel/config/gpio-sim/sqpose
  mkdir $C $C/bank0 && echo 4 > $C/bank0/num_lines && echo sqpose-sim > $C/bank0/label || return 1
  i=0
  for n in SQ_STATUS_LED SQ_SENSOR_PWR_EN SQ_ESTOP SQ_CAPTURE_TRIG; do
    mkdir $C/bank0/line$i && echo $n > $C/bank0/line$i/name || return 1
    i=$((i + 1))
  done
  echo 1 > $C/live || return 1
  export SQPOSE_GPIO_SIM=/sys/devices/platform/$(cat $C/dev_name)/$(cat $C/bank0/chip_name)
  [ -d "$SQPOSE_GPIO_SIM" ] && GPIO_UP=1
}
USB_UP=0
usb_setup() {
  [ $USB_UP = 1 ] && return 0
  modprobe vhci-hcd && [ -e /sys/devices/platform/vhci_hcd.0/attach ] && USB_UP=1
}
kinect_configured() {
  for d in /sys/bus/usb/devices/*; do
    [ "$(cat $d/idVendor 2>/dev/null)" = 045e ] && [ "$(cat $d/idProduct 2>/dev/null)" = 02ae ] \
      && [ -n "$(cat $d/bConfigurationValue 2>/dev/null)" ] && return 0
  done
  return 1
}

# ---- the arm controller through can-utils ----
# arm STEP...: the project's codec writes the frames (sqpose-system-arm, counters kept in
# $ARM_STATE across calls), can-utils' cansend puts them on vcan0: "<ms> <id>#<hex>" lines.
arm() {
  sqpose-system-arm --state "$ARM_STATE" "$@" > /tmp/plan || return 1
  while read -r ms what; do
    cansend vcan0 "$what" || echo "cansend $what failed"
    [ "$ms" -gt 0 ] && usleep $((ms * 1000))
  done < /tmp/plan
}
# Commits in a candump -L log: PM_Status (0x688) with a tag (byte 1 high nibble), the
# request id (byte 2) and RESULT_READY (byte 3 = 05).
commits() { grep -ciE "688#..[1-9a-f].${1}05" "$2" 2>/dev/null; }
# until_commits ID N SECONDS LOG: AC_Alive at 10 Hz until N commits of request ID.
until_commits() {
  i=0
  while [ "$(commits $1 $4)" -lt $2 ] && [ $i -lt $(($3 * 2)) ]; do arm alive:5; i=$((i + 1)); done
  [ "$(commits $1 $4)" -ge $2 ]
}

daemon_can() {
  can_setup || return 1
  ARM_STATE=/tmp/arm-replay.state
  log=/tmp/candump-replay.log
  candump -L vcan0 > $log &
  cd_pid=$!
  sqposed --config /data/replay.conf > /tmp/sqposed-replay.log 2>&1 &
  d_pid=$!
  # 1.5 s of AC_Alive (the daemon reaches READY on its first depth frame), LOCATE request
  # 7 (camera frame, nearest, 20 s deadline), then AC_Alive until the commit (at most 60 s).
  arm alive:15 locate:7:20000
  until_commits 07 1 60 $log; ok=$?
  arm alive:3
  kill $d_pid; wait $d_pid; drc=$?
  kill $cd_pid
  echo "sqposed exited with $drc; commits of request 7: $(commits 07 $log)"
  echo "---- sqposed log ----"; cat /tmp/sqposed-replay.log
  putfile daemon_can.candump $log
  [ $ok -eq 0 ] && [ $drc -eq 0 ]
}

daemon_kinect() {
  can_setup && gpio_setup && usb_setup || return 1
  ARM_STATE=/tmp/arm-kinect.state
  E=$SQPOSE_GPIO_SIM/sim_gpio2/pull   # SQ_ESTOP
  echo pull-down > $E                 # contact closed: run
  sqpose-usbip-kinect /data/depth_m.f32 --port 1 > /tmp/usbip-kinect.log 2>&1 &
  k_pid=$!
  i=0; while ! kinect_configured && [ $i -lt 100 ]; do usleep 100000; i=$((i + 1)); done
  kinect_configured || { echo "the emulated Kinect was not configured"; cat /tmp/usbip-kinect.log; return 1; }
  sleep 2   # libusb (no udevd) lists devices once, at libusb_init
  log=/tmp/candump-kinect.log
  candump -L vcan0 > $log &
  cd_pid=$!
  sqposed --config /data/kinect.conf > /tmp/sqposed-kinect.log 2>&1 &
  d_pid=$!
  sleep 0.5
  echo pull-down > $E   # the daemon's request set the pull-up bias: drive the contact again
  # LOCATE 7 until its commit, then TRACK 8 until two commits, then the e-stop (and a
  # marker frame 0x7FF on the bus, outside the daemon's filter), then 3 s more.
  arm alive:15 locate:7:20000
  until_commits 07 1 60 $log; ok=$?
  arm track:8:20000
  until_commits 08 2 90 $log || ok=1
  echo pull-up > $E
  cansend vcan0 7FF#E5
  echo "e-stop asserted at uptime $(up) s"
  arm alive:30
  kill $d_pid; wait $d_pid; drc=$?
  kill $k_pid; wait $k_pid
  kill $cd_pid
  echo "sqposed exited with $drc; commits: request 7 $(commits 07 $log), request 8 $(commits 08 $log)"
  echo "---- sqposed log ----"; cat /tmp/sqposed-kinect.log
  echo "---- emulated Kinect ----"; cat /tmp/usbip-kinect.log
  putfile daemon_kinect.candump $log
  [ $ok -eq 0 ] && [ $drc -eq 0 ]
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
if wanted daemon_can; then
  begin daemon_can; daemon_can >&3 2>&3; end daemon_can $?
fi
if wanted daemon_kinect; then
  begin daemon_kinect; daemon_kinect >&3 2>&3; end daemon_kinect $?
fi

say "=== GUEST done at uptime $(up) s"
dmesg | grep -iE 'warn|bug|oops|taint' | head -20 > /tmp/dmesg.txt
putfile dmesg /tmp/dmesg.txt
sync
printf '\000' | dd of=/dev/port bs=1 seek=244 count=1 2>/dev/null   # isa-debug-exit: qemu exits 1
poweroff -f
