#!/usr/bin/env bash
# Run a DIAS swarm as if on separate hosts: the field, the recorder and each robot in its
# own Linux network namespace, joined by veth links to a bridge, reaching one another only
# through their Zenoh endpoints. Gossip (consensus) is published best-effort and goes over
# UDP; liveliness, the field's answers, the other messages and the recorder stay on TCP.
# nftables drops a chosen share of the UDP packets arriving at each robot: real loss, not
# the seeded rule. Scores the recording like local.sh, and removes every namespace it made
# on every exit path.
#
# Exit status: 0 scored (result.json written), 1 the run failed (every robot lost, or the
#              recording incomplete), 2 bad input, 3 this machine cannot make namespaces
#              (needs root, iproute2's ip netns and nft), 130/143 interrupted
set -uo pipefail

usage() {
  cat <<'USAGE'
usage: deploy/netns.sh [--udp-loss PCT] [scenario options] [algorithm options] [--out DIR]

Puts dias-fieldsim, dias-recorder and N dias-agent processes each in a network namespace
of its own (10.77.0.0/24 on a bridge), runs the swarm, then writes DIR/result.json,
DIR/run.png, the recording DIR/run.mcap, the per-process logs in DIR/logs/ and the
packets nftables dropped in DIR/drops.txt. Needs root, ip netns and nft.

network:    --udp-loss PCT   drop PCT% (0-100, steps of 0.1) of the UDP packets arriving
                             at each robot, on the input hook (default 20)
            --gossip-timeout S  how long a robot waits for a neighbour's gossip in a round
                             before going on without it (default 0.25 s; -p gossip_timeout)
scenario:   --set NAME --trial K | --scenario FILE | --random-sources M  --robots N  --seed S
algorithm:  --policy NAME  --max-iters N  -p NAME=VALUE  --found-rule RULE  --stop RULE
output:     --out DIR (default runs/netns-<run>; inside a Python project under
            ~/.local/share/dias/runs/)  --run NAME (default netns-<pid>)
            --start-timeout SECONDS (default 30)  --quiet

The namespaces are private to this machine, so the links are plain TCP and UDP (Zenoh's
UDP links carry no TLS); across real machines use local.sh's certificates and TLS, see
docs/runtime.md.

exit status: 0 scored, 1 the run failed, 2 bad input, 3 no namespaces here,
             130/143 interrupted

example: sudo deploy/netns.sh --set paper3 --trial 0 --udp-loss 20 --out runs/netns-t0
USAGE
}

die() { echo "netns.sh: error: $*" >&2; exit 2; }
cannot() { echo "netns.sh: cannot run here: $*" >&2; exit 3; }

SCEN=() ALGO=() OUT="" RUN="netns-$$" QUIET=0 TIMEOUT=30 LOSS=20 GOSSIP=0.25
while [ $# -gt 0 ]; do
  case "$1" in
    -h|--help) usage; exit 0 ;;
    --set|--trial|--scenario|--random-sources|--robots|--seed)
      [ $# -ge 2 ] || die "$1 needs a value"; SCEN+=("$1" "$2"); shift 2 ;;
    --policy|--max-iters|--found-rule|--stop|-p|--param)
      [ $# -ge 2 ] || die "$1 needs a value"; ALGO+=("$1" "$2"); shift 2 ;;
    --udp-loss) [ $# -ge 2 ] || die "--udp-loss needs a value"; LOSS="$2"; shift 2 ;;
    --gossip-timeout) [ $# -ge 2 ] || die "--gossip-timeout needs a value"; GOSSIP="$2"; shift 2 ;;
    --out) [ $# -ge 2 ] || die "--out needs a value"; OUT="$2"; shift 2 ;;
    --run) [ $# -ge 2 ] || die "--run needs a value"; RUN="$2"; shift 2 ;;
    --start-timeout) [ $# -ge 2 ] || die "--start-timeout needs a value"; TIMEOUT="$2"; shift 2 ;;
    --quiet) QUIET=1; shift ;;
    *) die "unknown option '$1' (see deploy/netns.sh --help)" ;;
  esac
done

# The drop threshold in tenths of a percent: nftables compares integers.
PERMILLE=$(awk -v p="$LOSS" 'BEGIN { if (p ~ /^[0-9]+(\.[0-9])?$/ && p <= 100) printf "%d", p * 10 + 0.5; else print "bad" }')
[ "$PERMILLE" != bad ] || die "--udp-loss must be a percentage 0-100 in steps of 0.1, got '$LOSS'"

ME=netns.sh
# shellcheck source=deploy/swarm-lib.sh
. "$(dirname "${BASH_SOURCE[0]}")/swarm-lib.sh"
find_bin dias-fieldsim dias-recorder dias-agent dias-report

N=$("$PY" -m fieldsim.cli_args "${SCEN[@]}") || exit 2
[ "$N" -le 200 ] || die "at most 200 robots fit this script's /24 network"
ALGO+=(-p "gossip_timeout=$GOSSIP")
"$BIN/dias-agent" --id 0 --run "$RUN" "${SCEN[@]}" "${ALGO[@]}" \
  --start-timeout "$TIMEOUT" --check --quiet || exit 2

[ "$(id -u)" = 0 ] || cannot "network namespaces need root (run it with sudo)"
command -v ip >/dev/null || cannot "ip (iproute2) is not installed"
command -v nft >/dev/null || cannot "nft is not installed (apt-get install nftables)"

[ -n "$OUT" ] || OUT="$("$PY" -c 'from swarm.cliutil import runs_dir; print(runs_dir())')/$RUN"
mkdir -p "$OUT/logs" || die "cannot create $OUT"
[ -w "$OUT" ] || die "cannot write to $OUT"
rm -f "$OUT/run.mcap" "$OUT/result.json" "$OUT/run.png" "$OUT/drops.txt" "$OUT/field-memory.json"

# Namespace names must be short and unique to this run.
TAG="d$$"
HUB="$TAG-hub"
NAMES=(field rec)
for ((i = 0; i < N; i++)); do NAMES+=("r$i"); done
NETNS=() PIDS=()
cleanup() {
  local ns
  stop_all
  for ns in "${NETNS[@]}"; do ip netns del "$ns" 2>/dev/null; done
  NETNS=() PIDS=()
}
trap 'cleanup; exit 130' INT
trap 'cleanup; exit 143' TERM
trap 'cleanup' EXIT

ip netns add "$HUB" 2>/dev/null || cannot "ip netns add failed (no permission for namespaces here?)"
NETNS+=("$HUB")
ip -n "$HUB" link add br0 type bridge && ip -n "$HUB" link set br0 up || cannot "no bridge support"
addr() { # the address of node k (0 field, 1 recorder, 2.. robots)
  echo "10.77.0.$(($1 + 1))"
}
for k in "${!NAMES[@]}"; do
  ns="$TAG-${NAMES[$k]}"
  ip netns add "$ns" || cannot "ip netns add $ns failed"
  NETNS+=("$ns")
  ip link add "v$k" netns "$HUB" type veth peer name eth0 netns "$ns" || cannot "no veth support"
  ip -n "$HUB" link set "v$k" master br0 up
  ip -n "$ns" addr add "$(addr "$k")/24" dev eth0
  ip -n "$ns" link set eth0 up
  ip -n "$ns" link set lo up
done
# Two links between robots, TCP and UDP: best-effort publishers (the gossip) take UDP.
ZCFG="$OUT/zenoh-netns.json5"
cat >"$ZCFG" <<'JSON'
{ mode: "peer", scouting: { multicast: { enabled: false } },
  transport: { unicast: { max_links: 2 } } }
JSON
FIELD_EP="tcp/$(addr 0):7447"

in_ns() { local ns="$TAG-$1"; shift; ip netns exec "$ns" "$@"; }
# Until namespace NAME reaches TCP port 7447 at ADDR (bounded): a robot that cannot reach
# the field is a broken link, said here with its namespace's state, not 30 s later as a
# robot that "gave up waiting".
reaches() { # NAME ADDR
  local _
  for _ in $(seq 50); do
    in_ns "$1" timeout 1 bash -c "exec 3<>/dev/tcp/$2/7447" 2>/dev/null && return 0
    sleep 0.2
  done
  { ip -n "$TAG-$1" addr; ip -n "$HUB" link; } >"$OUT/logs/link-$1.txt" 2>&1
  echo "$ME: error: namespace $TAG-$1 cannot reach $2:7447 (its links: $OUT/logs/link-$1.txt)" >&2
  return 1
}
# for a background process (`start_in NAME cmd... &`): the subshell becomes the process, so
# $! is its pid and stop_all reaches it, not a shell waiting for it
start_in() { local ns="$TAG-$1"; shift; exec ip netns exec "$ns" "$@"; }

start_in field "$BIN/dias-fieldsim" --run "$RUN" --listen "$FIELD_EP" --zenoh-config "$ZCFG" \
  --grace 0 --memory "$OUT/field-memory.json" "${SCEN[@]}" 2>"$OUT/logs/field.log" &
PIDS+=($!)
start_in rec "$BIN/dias-recorder" --run "$RUN" --listen "tcp/$(addr 1):7447" \
  --connect "$FIELD_EP" --zenoh-config "$ZCFG" --out "$OUT/run.mcap" --grace 0.5 \
  >"$OUT/logs/recorder.out" 2>"$OUT/logs/recorder.log" &
RECORDER=$!
PIDS+=($RECORDER)
await_recorder
for ((i = 0; i < N; i++)); do reaches "r$i" "$(addr 0)" || exit 1; done
say "run $RUN: $N robots in namespaces $TAG-r0..r$((N - 1)), field on $FIELD_EP, $LOSS% UDP loss"

# Robot i connects to the field and to the robots below it, over TCP and UDP: one opener
# per pair (no two sides racing to open the same pair's links), none to itself.
AGENTS=()
for ((i = 0; i < N; i++)); do
  me="$(addr $((i + 2))):7447"
  CONNECT=(--connect "$FIELD_EP")
  for ((j = 0; j < i; j++)); do
    CONNECT+=(--connect "tcp/$(addr $((j + 2))):7447" --connect "udp/$(addr $((j + 2))):7447")
  done
  start_in "r$i" "$BIN/dias-agent" --id "$i" --run "$RUN" --listen "tcp/$me" --listen "udp/$me" \
    "${CONNECT[@]}" --zenoh-config "$ZCFG" --best-effort-gossip --start-timeout "$TIMEOUT" \
    "${SCEN[@]}" "${ALGO[@]}" 2>"$OUT/logs/agent-$i.log" &
  AGENTS+=($!)
  PIDS+=($!)
done

# Real loss: each robot's namespace drops PCT% of the UDP packets it receives (on input:
# dropping on output makes sendto fail and Zenoh's UDP link die).  Loaded once every robot
# is up.  Zenoh opens a pair's UDP link when the robot starts; with the loss already on, a
# lost handshake packet left the pairs' gossip on TCP for the whole run, where nothing is
# lost (seen in CI: 5 packets dropped, no gossip wait timed out, consensus exact).
up=0
for _ in $(seq $((${TIMEOUT%.*} * 10 + 10))); do
  up=$(grep -c "robot [0-9]* up" "$OUT/logs/recorder.log" 2>/dev/null)
  [ "$up" -ge "$N" ] && break
  sleep 0.1
done
for ((i = 0; i < N; i++)); do
  ip netns exec "$TAG-r$i" nft -f - <<NFT || cannot "nft could not load the drop rule"
table inet dias {
  chain input {
    type filter hook input priority 0; policy accept;
    meta l4proto udp numgen random mod 1000 < $PERMILLE counter drop
  }
}
NFT
done

await_robots
for ((i = 0; i < N; i++)); do
  echo "robot $i: $(in_ns "r$i" nft list chain inet dias input | grep -o 'packets [0-9]*' | head -1) of UDP dropped on input"
done >"$OUT/drops.txt"
[ $QUIET = 1 ] || cat "$OUT/drops.txt" >&2
finish_run cleanup
