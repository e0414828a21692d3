#!/usr/bin/env bash
# Real-time tuning of the RTHS PC. Prints what it would change; run with --apply (as root) to do it.
#   deploy/linux/rt-tune.sh [--apply] [--nic eth1] [--core 3]
set -euo pipefail
APPLY=0; NIC=""; CORE=3
while [ $# -gt 0 ]; do
  case "$1" in
    --apply) APPLY=1 ;;
    --nic) NIC="$2"; shift ;;
    --core) CORE="$2"; shift ;;
    *) echo "usage: $0 [--apply] [--nic IFACE] [--core N]"; exit 2 ;;
  esac
  shift
done
do_() { if [ "$APPLY" = 1 ]; then echo "+ $*"; eval "$@"; else echo "would run: $*"; fi; }

echo "== kernel"
if uname -v | grep -q PREEMPT_RT || [ "$(cat /sys/kernel/realtime 2>/dev/null)" = 1 ]; then
  echo "PREEMPT_RT kernel: yes"
else
  echo "PREEMPT_RT kernel: no. Install one (Debian: linux-image-rt-amd64) for sub-100 us jitter."
fi

echo "== CPU frequency governor: performance on every core"
for g in /sys/devices/system/cpu/cpu*/cpufreq/scaling_governor; do
  [ -e "$g" ] && do_ "echo performance > $g"
done

echo "== isolated core for the server (core $CORE)"
if grep -q "isolcpus" /proc/cmdline; then
  echo "kernel command line already isolates: $(grep -o 'isolcpus=[^ ]*' /proc/cmdline)"
else
  echo "advice: add 'isolcpus=$CORE nohz_full=$CORE rcu_nocbs=$CORE' to GRUB_CMDLINE_LINUX, update-grub, reboot;"
  echo "        the systemd unit pins the server to CPUAffinity=$CORE."
fi

echo "== irqbalance off, RSI NIC interrupts away from core $CORE"
if systemctl is-active --quiet irqbalance 2>/dev/null; then do_ "systemctl stop irqbalance"; fi
if [ -n "$NIC" ]; then
  for irq in $(grep "$NIC" /proc/interrupts | cut -d: -f1 | tr -d ' '); do
    do_ "echo 1 > /proc/irq/$irq/smp_affinity_list"
  done
  do_ "ethtool -C $NIC rx-usecs 0 tx-usecs 0 || true"
else
  echo "give --nic IFACE (the RSI network, another subnet than KLI) to move its interrupts and turn off coalescing"
fi

echo "== memory lock and real-time priority limits for the rthshil user"
if [ ! -e /etc/security/limits.d/rthshil.conf ]; then
  do_ "printf 'rthshil - rtprio 90\nrthshil - memlock unlimited\n' > /etc/security/limits.d/rthshil.conf"
fi
echo "done. Check with: rthshil doctor --config deploy/rthshil.toml"
