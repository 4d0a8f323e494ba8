#!/usr/bin/env bash
# The loop across two computers, on one machine: the sim (the "robot computer") in one network
# namespace, controller, trajectory and recorder (the "control computer", `cop-balance run
# --no-sim`) in another, joined by a veth pair; DDS discovers and talks across it (UDP only,
# discovery range SUBNET). Lockstep: the loop closes over the link; the bag is written on the
# control side. Needs root (ip netns).
#
#   scripts/two_hosts.sh OUT_DIR [SIM_SECONDS] [--secure KEYSTORE]
#
# --secure: SROS2 on both sides (cop-balance secure KEYSTORE prepares the keystore; the sim runs
# in its enclave /cop_balance/sim, the control side with `run --secure`); needs a venv with
# Fast DDS built with security: VENV (default .venv; docs/hardware.md, "Who may command the
# robot"). Exit 77 without root or without `ip` (nothing was run). docs/robots.md, "Across two
# hosts".
set -euo pipefail
OUT=${1:?usage: scripts/two_hosts.sh OUT_DIR [SIM_SECONDS] [--secure KEYSTORE]}
SIM_S=10
if [ $# -ge 2 ] && [ "$2" != --secure ]; then SIM_S=$2; shift; fi
shift
KEYSTORE=
if [ $# -ge 2 ] && [ "$1" = --secure ]; then KEYSTORE=$2; fi
ROOT=$(cd "$(dirname "$0")/.." && pwd)
VENV=${VENV:-.venv}
if [ "$(id -u)" != 0 ] || ! command -v ip >/dev/null; then
    echo "two_hosts: needs root and iproute2 (ip netns); nothing was run" >&2
    exit 77
fi
TAG=$$
ROBOT=cbrobot$TAG
CONTROL=cbcontrol$TAG
VR=cbr$TAG
VC=cbc$TAG
SIM_PID=
cleanup() {
    [ -n "$SIM_PID" ] && kill -INT "$SIM_PID" 2>/dev/null && wait "$SIM_PID" 2>/dev/null || true
    ip netns del "$ROBOT" 2>/dev/null || true
    ip netns del "$CONTROL" 2>/dev/null || true
}
trap cleanup EXIT
ip netns add "$ROBOT"
ip netns add "$CONTROL"
ip link add "$VR" type veth peer name "$VC"
ip link set "$VR" netns "$ROBOT"
ip link set "$VC" netns "$CONTROL"
ip -n "$ROBOT" addr add 10.77.0.1/24 dev "$VR"
ip -n "$CONTROL" addr add 10.77.0.2/24 dev "$VC"
for ns_dev in "$ROBOT:$VR" "$CONTROL:$VC"; do
    ns=${ns_dev%%:*}
    dev=${ns_dev##*:}
    ip -n "$ns" link set lo up
    ip -n "$ns" link set "$dev" up
    # DDS discovery is multicast: route it over the link.
    ip -n "$ns" route add 224.0.0.0/4 dev "$dev"
done
# What opens discovery beyond localhost (cop-balance keeps LOCALHOST unless one is set), and
# UDP only: the two namespaces share /dev/shm, so Fast DDS would otherwise use shared memory.
export ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET
export FASTDDS_BUILTIN_TRANSPORTS=UDPv4
export ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-0}
mkdir -p "$OUT"
cd "$ROOT"
# The robot computer: the sim, lockstep, waiting for controller, recorder and markers node.
PROFILE=$ROOT/cop_balance_msgs_py/cop_balance_msgs_py/fastdds.xml
# No max_sim_time: the control side counts SIM_SECONDS from its first desired CoP, which
# comes at whatever sim time the trajectory's start-up took (lockstep: the loop runs from the
# first sample); the sim stands still once the controller stops and ends with the script.
SECURE_ENV=()
SIM_ENCLAVE=()
RUN_SECURE=()
if [ -n "$KEYSTORE" ]; then
    # The keystore for this domain (both sides read it: one machine here; two computers
    # would each get their enclaves' files), then the sim in its enclave.
    "$VENV/bin/cop-balance" secure "$KEYSTORE" > "$OUT/secure.txt"
    SECURE_ENV=(ROS_SECURITY_KEYSTORE="$(cd "$KEYSTORE" && pwd)" ROS_SECURITY_ENABLE=true
                ROS_SECURITY_STRATEGY=Enforce)
    SIM_ENCLAVE=(--enclave /cop_balance/sim)
    RUN_SECURE=(--secure "$KEYSTORE")
fi
ip netns exec "$ROBOT" env FASTRTPS_DEFAULT_PROFILES_FILE="$PROFILE" "${SECURE_ENV[@]}" \
    "$VENV/bin/sim_node" --ros-args \
    --params-file config/cop_balance.yaml -p min_subscribers:=3 \
    -p min_clock_subscribers:=2 -p min_truth_subscribers:=1 "${SIM_ENCLAVE[@]}" \
    > "$OUT/sim.log" 2>&1 &
SIM_PID=$!
# The control computer: controller, recorder, then the trajectory (run --no-sim), until the
# sim's stamps have advanced SIM_SECONDS.
ip netns exec "$CONTROL" "$VENV/bin/cop-balance" run --no-sim --out "$OUT" \
    --duration "$SIM_S" --title "sim in $ROBOT, control in $CONTROL" "${RUN_SECURE[@]}"
# What crossed the link (the robot computer's side of it).
ip -n "$ROBOT" -s -j link show "$VR" | python3 -c '
import json, sys
s = json.load(sys.stdin)[0]["stats64"]
tx, rx = s["tx"], s["rx"]
print("link: the robot computer sent %.1f MB (%d packets), received %.1f MB (%d packets)"
      % (tx["bytes"] / 1e6, tx["packets"], rx["bytes"] / 1e6, rx["packets"]))'
