#!/usr/bin/env bash
# ctest system.vm (the fixture of every system.* test): builds the gpio-sim module (cached
# in the build tree), writes the scene, builds the initramfs from this build's programs,
# boots Debian's kernel under qemu-system-x86_64 (TCG) and splits what the guest reports
# on its second serial port into one log and return code per scenario under OUT; the
# system.<scenario> tests judge those. Fails when the set-up is missing, when the guest
# does not finish (hang, panic, watchdog) or when qemu cannot run; not when a scenario
# fails (that is the scenario's own test). A guest that reached /init and then hung or
# died passes here: its unreported scenarios fail, and so does system.guest_finished.
#
#   run-vm.sh --source DIR --build DIR --scene PROGRAM --programs LIST --out DIR
#   environment: SQPOSE_SYSTEM_ONLY=can,gpio (a subset), SQPOSE_SYSTEM_TIMEOUT (s, 600)
set -euo pipefail

while [ $# -gt 0 ]; do
  case "$1" in
    --source) src=$2 ;; --build) build=$2 ;; --scene) scene=$2 ;; --programs) programs=$2 ;; --out) out=$2 ;;
    *) echo "run-vm.sh: unknown argument $1" >&2; exit 2 ;;
  esac
  shift 2
done
here="$src/tests/system"
cache="$src/.cache/system"
fail() { echo "system.vm: FAIL: $*" >&2; exit 1; }
now() { date +%s.%N; }
since() { awk -v a="$1" -v b="$(now)" 'BEGIN { printf "%.1f", b - a }'; }

# ---- what set-up must have put down ----
setup_hint="run scripts/setup-system as root (scripts/setup runs it); nothing is downloaded at test time"
[ -f "$cache/kver" ] || fail "no guest kernel in $cache: $setup_hint"
kver=$(cat "$cache/kver")
[ -f "$cache/ok-$kver" ] || fail "the set-up of $cache did not finish: $setup_hint"
vmlinuz="$cache/kernel/boot/vmlinuz-$kver"
busybox="$cache/busybox/bin/busybox"
for f in "$vmlinuz" "$busybox" "$cache/gpio-sim/gpio-sim.c" "$cache/kernel/lib/modules/$kver/modules.dep"; do
  [ -e "$f" ] || fail "$f is missing: $setup_hint"
done
for p in qemu-system-x86_64 cpio gzip timeout candump cansend tc ip make; do
  command -v "$p" >/dev/null || fail "$p is not installed: $setup_hint"
done
headers="/usr/src/linux-headers-$kver"
[ -d "$headers" ] || fail "$headers is missing (linux-headers-$kver): $setup_hint"

mkdir -p "$out"
rm -f "$out"/*.log "$out"/*.rc "$out"/files/* 2>/dev/null || true
mkdir -p "$out/files"
t_all=$(now)

# ---- gpio-sim, out of tree (Debian's kernel has neither GPIO_SIM nor IRQ_SIM) ----
ko="$build/gpio-sim/gpio-sim-oot.ko"
if [ ! -f "$ko" ] || [ "$cache/gpio-sim/gpio-sim.c" -nt "$ko" ] || [ "$0" -nt "$ko" ]; then
  t=$(now)
  rm -rf "$build/gpio-sim"
  mkdir -p "$build/gpio-sim"
  cp "$cache/gpio-sim/gpio-sim.c" "$cache/gpio-sim/gpiolib.h" "$cache/gpio-sim/irq_sim.c" "$build/gpio-sim/"
  # irq_to_desc() is not exported to modules; generic_handle_irq() is (same effect here).
  sed -i 's/handle_simple_irq(irq_to_desc(irqnum));/generic_handle_irq(irqnum);/' "$build/gpio-sim/irq_sim.c"
  grep -q 'generic_handle_irq(irqnum);' "$build/gpio-sim/irq_sim.c" || fail "the irq_sim.c patch did not apply"
  printf 'obj-m := gpio-sim-oot.o\ngpio-sim-oot-y := gpio-sim.o irq_sim.o\n' > "$build/gpio-sim/Makefile"
  make -s -C "$headers" M="$build/gpio-sim" modules > "$build/gpio-sim/build.log" 2>&1 \
    || { cat "$build/gpio-sim/build.log" >&2; fail "gpio-sim did not build against $headers"; }
  echo "system.vm: built gpio-sim-oot.ko against linux-headers-$kver in $(since "$t") s" >&2
fi

# ---- the scene the daemon scenarios play ----
"$scene" "$build/scene" >/dev/null || fail "sqpose_system_scene failed"

# ---- initramfs ----
t=$(now)
root="$build/initramfs"
rm -rf "$root"
mkdir -p "$root"/{bin,sbin,dev,proc,sys,tmp,run,data,etc,lib/modules/"$kver"/extra}
cp "$busybox" "$root/bin/busybox"
for a in $("$busybox" --list); do [ "$a" = busybox ] || ln -sf busybox "$root/bin/$a"; done
md="$cache/kernel/lib/modules/$kver"
mods="can can-raw vcan videodev vivid vhci-hcd configfs"
for m in $mods; do
  pat=$(echo "$m" | sed 's/[-_]/[-_]/g')
  line=$(grep -E "/${pat}\.ko:" "$md/modules.dep" || true)
  [ -n "$line" ] || fail "module $m is not in the guest kernel's modules.dep"
  for f in $(echo "$line" | tr -d ':'); do
    mkdir -p "$root/lib/modules/$kver/$(dirname "$f")"
    cp -n "$md/$f" "$root/lib/modules/$kver/$f"
  done
done
cp "$ko" "$root/lib/modules/$kver/extra/"
cp "$md/modules.builtin" "$md/modules.order" "$root/lib/modules/$kver/"
"$busybox" depmod -b "$root" "$kver"
copy_prog() {  # a program and the shared libraries ldd names
  local dest=$2
  cp "$1" "$root$dest/"
  if ldd "$1" >/dev/null 2>&1; then
    for l in $(ldd "$1" | grep -o '/[^ ]*'); do
      mkdir -p "$root$(dirname "$l")"
      cp -Ln "$l" "$root$l" 2>/dev/null || true
    done
  fi
}
mkdir -p "$root/usr/bin" "$root/usr/sbin"
while read -r p; do [ -n "$p" ] && copy_prog "$p" /bin; done < "$programs"
for p in candump cansend; do copy_prog "$(command -v $p)" /usr/bin; done
for p in tc ip; do copy_prog "$(command -v $p)" /usr/sbin; done
if command -v v4l2-ctl >/dev/null; then copy_prog "$(command -v v4l2-ctl)" /usr/bin; fi
rm -f "$root/bin/ip" "$root/bin/tc"  # iproute2's, not busybox's applets
cp -r "$build/scene/." "$root/data/"
cp "$here/guest/init.sh" "$root/init"
cp "$here/guest/scenarios.sh" "$root/scenarios.sh"
chmod +x "$root/init"
(cd "$root" && find . | cpio -o -H newc --quiet) | gzip -1 > "$build/initramfs.cpio.gz"
echo "system.vm: initramfs $(du -h "$build/initramfs.cpio.gz" | cut -f1) in $(since "$t") s" >&2

# ---- boot ----
limit=${SQPOSE_SYSTEM_TIMEOUT:-600}
only=${SQPOSE_SYSTEM_ONLY:-all}
t=$(now)
set +e
timeout -k 10 "$limit" qemu-system-x86_64 -m 1536 -smp 2 -no-reboot -nic none \
  -display none -monitor none -serial "file:$out/console.log" -serial "file:$out/results.log" \
  -kernel "$vmlinuz" -initrd "$build/initramfs.cpio.gz" \
  -append "console=ttyS0 panic=-1 quiet sqpose.only=$only sqpose.watchdog=$((limit - 30))" \
  -device isa-debug-exit,iobase=0xf4,iosize=0x04 < /dev/null
rc=$?
set -e
wall=$(since "$t")
# isa-debug-exit: status (v << 1) | 1; the guest writes 0 when it ran to the end.
case $rc in
  1) verdict="finished: the guest ran every scenario" ;;
  124|137) verdict="HUNG: qemu killed after $limit s" ;;
  0) verdict="the guest powered off without finishing (kernel panic or guest watchdog)" ;;
  *) verdict="qemu exit status $rc" ;;
esac

# ---- split the guest's report: === BEGIN name / === END name rc=N / === FILE name ----
awk -v out="$out" '
  /^=== BEGIN / { lg = out "/" $3 ".log"; printf "" > lg; next }
  /^=== END /   { split($4, a, "="); print a[2] > (out "/" $3 ".rc"); close(out "/" $3 ".rc");
                  close(lg); lg = ""; next }
  /^=== FILE /  { file = out "/files/" $3; printf "" > file; next }
  /^=== ENDFILE/ { close(file); file = ""; next }
  { if (file != "") print > file; else if (lg != "") print > lg; else print > (out "/guest.log") }
' <(tr -d '\r' < "$out/results.log")
grep -a '^=== GUEST' "$out/results.log" | tr -d '\r' >&2 || true
echo "system.vm: qemu wall time $wall s ($verdict); whole fixture $(since "$t_all") s" >&2
for f in "$out"/*.rc; do
  [ -e "$f" ] || continue
  echo "system.vm:   $(basename "$f" .rc): rc=$(cat "$f")" >&2
done
echo "$verdict" > "$out/vm.verdict"
if [ "$rc" -ne 1 ]; then
  echo "---- last lines of the guest console ($out/console.log) ----" >&2
  tail -n 40 "$out/console.log" | tr -d '\r' >&2 || true
  # A guest that got to /init reported what it could: the scenarios judge themselves (the
  # unreported ones fail) and system.guest_finished fails. One that did not fails here.
  grep -aq '^=== GUEST init' "$out/results.log" || fail "the guest never reached /init: $verdict"
fi
