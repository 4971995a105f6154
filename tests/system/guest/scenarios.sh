#!/bin/sh
# Shared by the system-test guest's /init and its scenario scripts (sourced): set-up of the
# drivers, the arm controller through can-utils, and the two daemon scenarios.
say() { echo "$*" >&3; }
up() { cut -d' ' -f1 /proc/uptime; }
putfile() {
  say "=== FILE $1"
  [ -f "$2" ] && cat "$2" >&3
  say "=== ENDFILE"
}
# ---- shared set-up (idempotent: init and the scenario scripts call it) ----
can_setup() {
  [ -e /sys/class/net/vcan0 ] && return 0
  modprobe can && modprobe can-raw && modprobe vcan && ip link add dev vcan0 type vcan && ip link set vcan0 up
}
gpio_setup() {  # gpio-sim chip with the reference board's line names (see gpio_system_test.cpp)
  C=/sys/kernel/config/gpio-sim/sqpose
  if [ "$(cat $C/live 2>/dev/null)" = 1 ]; then
    export SQPOSE_GPIO_SIM=/sys/devices/platform/$(cat $C/dev_name)/$(cat $C/bank0/chip_name)
    return 0
  fi
  modprobe gpio-sim-oot || return 1
  grep -q ' /sys/kernel/config ' /proc/mounts || mount -t configfs none /sys/kernel/config || return 1
  mkdir $C $C/bank0 && echo 4 > $C/bank0/num_lines && echo sqpose-sim > $C/bank0/label || return 1
  i=0
  for n in SQ_STATUS_LED SQ_SENSOR_PWR_EN SQ_ESTOP SQ_CAPTURE_TRIG; do
    mkdir $C/bank0/line$i && echo $n > $C/bank0/line$i/name || return 1
    i=$((i + 1))
  done
  echo 1 > $C/live || return 1
  export SQPOSE_GPIO_SIM=/sys/devices/platform/$(cat $C/dev_name)/$(cat $C/bank0/chip_name)
  [ -d "$SQPOSE_GPIO_SIM" ]
}
usb_setup() {
  modprobe vhci-hcd && [ -e /sys/devices/platform/vhci_hcd.0/attach ]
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
# until_commits ID N SECONDS LOG PID: AC_Alive at 10 Hz until N commits of request ID, for
# at most SECONDS of guest uptime, and only while the daemon (PID) runs.
until_commits() {
  t_end=$(awk -v u="$(up)" -v s="$3" 'BEGIN { printf "%d", u + s }')
  while [ "$(commits $1 $4)" -lt $2 ]; do
    kill -0 $5 2>/dev/null || { echo "sqposed is gone (waiting for request $1)"; return 1; }
    [ "$(cut -d. -f1 /proc/uptime)" -lt "$t_end" ] || { echo "no $2 commit(s) of request $1 within $3 s"; return 1; }
    arm alive:5
  done
  echo "request $1: $(commits $1 $4) commit(s) at uptime $(up) s"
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
  until_commits 07 1 60 $log $d_pid; ok=$?
  arm alive:3
  kill $d_pid 2>/dev/null; wait $d_pid; drc=$?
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
  # 10 fps: a Debug daemon under TCG analyses a frame in seconds anyway, and a lighter
  # stream leaves the emulated machine room to answer control transfers within 500 ms.
  sqpose-usbip-kinect /data/depth_m.f32 --port 1 --fps 10 > /tmp/usbip-kinect.log 2>&1 &
  k_pid=$!
  i=0; while ! kinect_configured && [ $i -lt 100 ]; do usleep 100000; i=$((i + 1)); done
  kinect_configured || { echo "the emulated Kinect was not configured"; cat /tmp/usbip-kinect.log; return 1; }
  sleep 2   # libusb (no udevd) lists devices once, at libusb_init
  log=/tmp/candump-kinect.log
  candump -L vcan0 > $log &
  cd_pid=$!
  echo "emulated Kinect configured at uptime $(up) s; starting sqposed"
  # sqposed exits when it finds no camera at start-up (systemd restarts it on the board);
  # without udevd libusb can miss a camera configured moments before: restart it, twice.
  for attempt in 1 2 3; do
    sqposed --config /data/kinect.conf > /tmp/sqposed-kinect.log 2>&1 &
    d_pid=$!
    sleep 3
    kill -0 $d_pid 2>/dev/null && break
    echo "sqposed exited at start-up (attempt $attempt):"; cat /tmp/sqposed-kinect.log
  done
  sleep 0.5
  echo pull-down > $E   # the daemon's request set the pull-up bias: drive the contact again
  # LOCATE 7 until its commit, then TRACK 8 until two commits, then the e-stop (and a
  # marker frame 0x7FF on the bus, outside the daemon's filter), then 3 s more.
  arm alive:15 locate:7:20000
  until_commits 07 1 60 $log $d_pid; ok=$?
  arm track:8:20000
  until_commits 08 2 90 $log $d_pid || ok=1
  echo pull-up > $E
  cansend vcan0 7FF#E5
  echo "e-stop asserted at uptime $(up) s"
  arm alive:30
  kill $d_pid 2>/dev/null; wait $d_pid; drc=$?
  kill $k_pid; wait $k_pid
  kill $cd_pid
  echo "sqposed exited with $drc; commits: request 7 $(commits 07 $log), request 8 $(commits 08 $log)"
  echo "---- sqposed log ----"; cat /tmp/sqposed-kinect.log
  echo "---- emulated Kinect ----"; cat /tmp/usbip-kinect.log
  putfile daemon_kinect.candump $log
  [ $ok -eq 0 ] && [ $drc -eq 0 ]
}

