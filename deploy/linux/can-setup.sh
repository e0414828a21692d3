#!/usr/bin/env bash
# CAN set-up for the force/torque sensor.
#   deploy/linux/can-setup.sh can0     the real bus at 1 Mbit/s (a 1 kHz force loop needs it)
#   deploy/linux/can-setup.sh vcan0    a virtual kernel bus for tests on a workstation
set -euo pipefail
IFACE="${1:-can0}"
if [[ "$IFACE" == vcan* ]]; then
  modprobe vcan
  ip link show "$IFACE" >/dev/null 2>&1 || ip link add dev "$IFACE" type vcan
  ip link set "$IFACE" up
else
  ip link set "$IFACE" down 2>/dev/null || true
  ip link set "$IFACE" type can bitrate 1000000 restart-ms 100
  ip link set "$IFACE" txqueuelen 1000
  ip link set "$IFACE" up
fi
ip -details link show "$IFACE"
echo "probe the sensor: ftsensor probe --interface socketcan --channel $IFACE"
