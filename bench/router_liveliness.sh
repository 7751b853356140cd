#!/usr/bin/env bash
# Does a Zenoh router carry liveliness tokens between nodes that cannot reach each other?
# The dias runtime counts its members by liveliness tokens, so a router as the meeting
# point works only if it does.  Three nodes, A and B on 10.66.0.0/24 and C on 10.67.0.0/24,
# and a Zenoh router (zenoh-python in router mode) in a namespace on both networks, which
# forwards no IP between them.  Every node connects to the router, declares a liveliness
# token and puts a sample every second; after 6 s (the router after 14) each says whose tokens it sees (by a
# liveliness subscriber with history, and by a liveliness query) and whose samples it got.
#
#   sudo bash bench/router_liveliness.sh --runs 5 [--mode client|peer]
#
# --stagger S starts B S seconds after A, and C S seconds after B (default 0: at once).
# --mode peer makes A and B peers that also connect to each other (C stays a client of the
# router: it cannot reach them).  Needs root, ip netns and the project's Python.
set -uo pipefail
RUNS=3 MODE=client STAGGER=0
while [ $# -gt 0 ]; do
  case "$1" in
    --runs) RUNS="$2"; shift 2 ;;
    --mode) MODE="$2"; shift 2 ;;
    --stagger) STAGGER="$2"; shift 2 ;;
    *) echo "usage: $0 [--runs K] [--mode client|peer] [--stagger SECONDS]" >&2; exit 2 ;;
  esac
done
[[ "$RUNS" =~ ^[1-9][0-9]*$ && "$MODE" =~ ^(client|peer)$ && "$STAGGER" =~ ^[0-9](\.[0-9])?$ ]] ||
  { echo "$0: bad --runs, --mode or --stagger" >&2; exit 2; }
PY="$(dirname "$0")/../.venv/bin/python"
[ -x "$PY" ] || PY=python3
TMP=$(mktemp -d) TAG="rl$$"
cleanup() { pkill -f "$TMP/probe.py" 2>/dev/null; for n in hub rt a b c; do ip netns del "$TAG-$n" 2>/dev/null; done; rm -rf "$TMP"; }
trap cleanup EXIT
cat >"$TMP/probe.py" <<'PY'
import json, sys, time, zenoh
name, mode, listen, connect = sys.argv[1], sys.argv[2], json.loads(sys.argv[3]), json.loads(sys.argv[4])
seconds = int(sys.argv[5]) if len(sys.argv) > 5 else 6  # the router outlives the nodes
cfg = zenoh.Config()
for path, value in (("mode", mode), ("listen/endpoints", listen), ("connect/endpoints", connect),
                    ("scouting/multicast/enabled", False)):
    cfg.insert_json5(path, json.dumps(value))
s = zenoh.open(cfg)
seen, got = set(), set()
watch = s.liveliness().declare_subscriber("t/*", lambda x: (seen.add if x.kind == zenoh.SampleKind.PUT else seen.discard)(str(x.key_expr)[2:]), history=True)
sub = s.declare_subscriber("d/*", lambda x: got.add(str(x.key_expr)[2:]))
time.sleep(1)
token = s.liveliness().declare_token(f"t/{name}")
for _ in range(seconds):
    time.sleep(1)
    s.put(f"d/{name}", b"x")
asked = {str(r.ok.key_expr)[2:] for r in s.liveliness().get("t/*", timeout=1.0) if r.ok}
print(json.dumps({"node": name, "subscriber": sorted(seen), "query": sorted(asked), "data": sorted(got)}))
s.close()
PY
for n in hub rt a b c; do ip netns add "$TAG-$n" || exit 3; done
for b in 0 1; do ip -n "$TAG-hub" link add "br$b" type bridge; ip -n "$TAG-hub" link set "br$b" up; done
link() { # NODE BRIDGE ADDRESS DEVICE
  ip link add "v$1$4" netns "$TAG-hub" type veth peer name "$4" netns "$TAG-$1"
  ip -n "$TAG-hub" link set "v$1$4" master "br$2" up
  ip -n "$TAG-$1" addr add "$3/24" dev "$4"; ip -n "$TAG-$1" link set "$4" up; ip -n "$TAG-$1" link set lo up
}
link rt 0 10.66.0.254 eth0; link rt 1 10.67.0.254 eth1; link a 0 10.66.0.2 eth0; link b 0 10.66.0.3 eth0
link c 1 10.67.0.2 eth0
ip netns exec "$TAG-rt" sysctl -qw net.ipv4.ip_forward=0
R0='["tcp/10.66.0.254:7447"]'
if [ "$MODE" = peer ]; then
  A=(peer '["tcp/10.66.0.2:7447"]' "$R0") B=(peer '["tcp/10.66.0.3:7447"]' '["tcp/10.66.0.254:7447","tcp/10.66.0.2:7447"]')
else
  A=(client '[]' "$R0") B=(client '[]' "$R0")
fi
tokens_ok=0 data_ok=0
for ((k = 1; k <= RUNS; k++)); do
  ip netns exec "$TAG-rt" "$PY" "$TMP/probe.py" R router '["tcp/10.66.0.254:7447","tcp/10.67.0.254:7447"]' '[]' 14 >"$TMP/R" &
  sleep 1
  ip netns exec "$TAG-a" "$PY" "$TMP/probe.py" A "${A[@]}" >"$TMP/A" &
  sleep "$STAGGER"
  ip netns exec "$TAG-b" "$PY" "$TMP/probe.py" B "${B[@]}" >"$TMP/B" &
  sleep "$STAGGER"
  ip netns exec "$TAG-c" "$PY" "$TMP/probe.py" C client '[]' '["tcp/10.67.0.254:7447"]' >"$TMP/C" &
  wait
  echo "run $k:"; cat "$TMP/A" "$TMP/B" "$TMP/C" | sed 's/^/  /'
  all='["A", "B", "C", "R"]'
  [ "$(grep -Fc "\"subscriber\": $all, \"query\": $all" "$TMP/A" "$TMP/B" "$TMP/C" | grep -c ':1')" = 3 ] && tokens_ok=$((tokens_ok + 1))
  [ "$(grep -Fc "\"data\": $all" "$TMP/A" "$TMP/B" "$TMP/C" | grep -c ':1')" = 3 ] && data_ok=$((data_ok + 1))
done
echo "mode $MODE, $RUNS runs: every node saw every token in $tokens_ok, got every node's samples in $data_ok"
