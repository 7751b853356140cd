#!/usr/bin/env bash
# Does a Zenoh router carry liveliness tokens (and data) between nodes that cannot reach
# each other?  The dias runtime counts its members by liveliness tokens, so a router as the
# meeting point works only if it does.  Nodes A and B sit on 10.66.0.0/24, node C on
# 10.67.0.0/24; routers are zenoh-python sessions in router mode (listening on their
# addresses, multicast scouting off) in namespaces that forward no IP between networks.
#
#   sudo bash bench/router_liveliness.sh --layout clients --runs 3 --stagger 1
#   sudo bash bench/router_liveliness.sh --layout peers,peers-one-router,peers-split,two-routers
#
# Every node declares a token t/NAME at start and puts d/NAME every second.  All nodes
# measure at ONE common wall-clock instant M (epoch seconds, fixed by this script 6 s
# after the last node was started) and stay alive until a second instant E = M + 4 s, so
# no token can vanish before anyone measures.  At M each node records whose tokens it sees
#   early: liveliness subscriber (history=True) declared at start,
#   late:  liveliness subscriber (history=True) declared at M - 2 s,
#   query: session.liveliness().get("t/*") issued at M,
# and from whom it had received samples by M.  One JSON line per node per run, then a
# summary table per layout: runs, runs in which every node saw every other node's token by
# each way, runs in which every node got samples from every other node.
#
# Layouts (--layout, a comma-separated list):
#   clients           router R on both networks; A, B, C clients of R
#   peers             A, B peers on network 1 connected to R and to each other; C client of R
#   peers-one-router  A, B, C peers, each connected only to R (A/B cannot reach C)
#   peers-split       as peers-one-router, but R's gateway.south puts the peers it meets on
#                     eth0 (network 1) and on eth1 (network 2) in two separate south regions
#   two-routers       R1 on network 1 and 10.68.0.0/24, R2 on network 2 and 10.68.0.0/24,
#                     R2 connects to R1 there; A, B clients of R1, C client of R2
# --stagger S starts B S seconds after A and C S seconds after B (default 0).
# Needs root, ip netns and the project's Python.  Exit 2: bad input; 3: no namespaces.
# Seen with zenoh-python 1.10.2 (zenoh >= 1.9 "regions"): every layout passes except
# peers-one-router, where a router does not relay between peers of one south region
# (routing.router.peers_failover_brokering is deprecated there and has no effect).
set -uo pipefail
RUNS=3 LAYOUTS=clients STAGGER=0
usage="usage: $0 [--layout clients|peers|peers-one-router|peers-split|two-routers[,...]] [--runs K] [--stagger SECONDS]"
while [ $# -gt 0 ]; do
  case "$1" in
    --runs|--layout|--stagger) [ $# -ge 2 ] || { echo "$0: $1 needs a value" >&2; exit 2; } ;;&
    --runs) RUNS="$2"; shift 2 ;;
    --layout) LAYOUTS="$2"; shift 2 ;;
    --stagger) STAGGER="$2"; shift 2 ;;
    *) echo "$usage" >&2; exit 2 ;;
  esac
done
[[ "$RUNS" =~ ^[1-9][0-9]*$ && "$STAGGER" =~ ^[0-9](\.[0-9])?$ &&
   "$LAYOUTS" =~ ^(clients|peers|peers-one-router|peers-split|two-routers)(,(clients|peers|peers-one-router|peers-split|two-routers))*$ ]] ||
  { echo "$0: bad --runs, --layout or --stagger" >&2; exit 2; }
[ "$(id -u)" = 0 ] || { echo "$0: needs root (ip netns)" >&2; exit 3; }
PY="$(cd "$(dirname "$0")/.." && pwd)/.venv/bin/python"
[ -x "$PY" ] || PY=python3
TMP=$(mktemp -d) TAG="rl$$" NS=(hub r1 r2 a b c) PIDS=()
teardown() { # end our processes (by pid) and remove our namespaces
  local p n
  for p in "${PIDS[@]}"; do kill "$p" 2>/dev/null; done
  for n in "${NS[@]}"; do
    for p in $(ip netns pids "$TAG-$n" 2>/dev/null); do kill -9 "$p" 2>/dev/null; done
    ip netns del "$TAG-$n" 2>/dev/null
  done
  PIDS=()
}
cleanup() { teardown; rm -rf "$TMP"; }
trap cleanup EXIT
trap 'exit 130' INT
trap 'exit 143' TERM

cat >"$TMP/probe.py" <<'PY'
# probe.py NAME MODE LISTEN CONNECT MEASURE END [OTHERS [EXTRA]]: a node (or, with MODE router, a
# router); EXTRA is a JSON object of further config paths and values
import json, os, sys, threading, time, zenoh
name, mode, listen, connect = sys.argv[1], sys.argv[2], json.loads(sys.argv[3]), json.loads(sys.argv[4])
measure, end = float(sys.argv[5]), float(sys.argv[6])
others = sys.argv[7].split(",") if len(sys.argv) > 7 and sys.argv[7] else []
extra = json.loads(sys.argv[8]) if len(sys.argv) > 8 else {}
label = json.loads(os.environ.get("RL_LABEL", "{}"))
started = time.time()
cfg = zenoh.Config()
for path, value in (("mode", mode), ("listen/endpoints", listen), ("connect/endpoints", connect),
                    ("scouting/multicast/enabled", False), *extra.items()):
    cfg.insert_json5(path, json.dumps(value))
s = zenoh.open(cfg)
opened = time.time()
def until(t):
    while (d := t - time.time()) > 0:
        time.sleep(min(d, 0.5))
def links():
    return {"routers": sorted(str(z) for z in s.info.routers_zid()),
            "peers": sorted(str(z) for z in s.info.peers_zid())}
if mode == "router":  # a plain router: no token, no data; says who it is and who it saw
    until(measure)
    print(json.dumps({**label, "router": name, "zid": str(s.info.zid()), "extra": extra, **links()}), flush=True)
    until(end + 1)
    s.close()
    sys.exit(0)
lock = threading.Lock()
def tracker(events):
    alive = set()
    def cb(x):
        who, now = str(x.key_expr)[2:], time.time()
        with lock:
            (alive.add if x.kind == zenoh.SampleKind.PUT else alive.discard)(who)
            events.append([round(now - measure, 2), "+" if x.kind == zenoh.SampleKind.PUT else "-", who])
    return alive, cb
early_events, late_events = [], []
early, cb = tracker(early_events)
watch = s.liveliness().declare_subscriber("t/*", cb, history=True)
got = {}
def on_data(x):
    with lock:
        if time.time() <= measure:
            who = str(x.key_expr)[2:]
            got[who] = got.get(who, 0) + 1
sub = s.declare_subscriber("d/*", on_data)
token = s.liveliness().declare_token(f"t/{name}")
stop = threading.Event()
def putter():
    while not stop.is_set():
        s.put(f"d/{name}", name.encode())
        stop.wait(1.0)
threading.Thread(target=putter, daemon=True).start()
until(measure - 2)
late, cb = tracker(late_events)
late_watch = s.liveliness().declare_subscriber("t/*", cb, history=True)
until(measure)
with lock:
    at_m = {"early": sorted(early), "late": sorted(late), "data": dict(sorted(got.items()))}
asked, t0 = set(), time.time()
for r in s.liveliness().get("t/*", timeout=2.0):
    if r.ok is not None:
        asked.add(str(r.ok.key_expr)[2:])
query_s = round(time.time() - t0, 2)
net = links()
until(end)
stop.set()
with lock:
    early_log = [e for e in early_events if e[1] == "-"]
print(json.dumps({**label, "node": name, "mode": mode, "zid": str(s.info.zid()),
                  "started": round(started - measure, 2), "opened": round(opened - measure, 2),
                  "early": at_m["early"], "late": at_m["late"], "query": sorted(asked),
                  "query_s": query_s, "data": at_m["data"], "early_deletes": early_log,
                  "others": others, **net}), flush=True)
token.undeclare()
s.close()
PY

cat >"$TMP/summary.py" <<'PY'
# summary.py FILE...: one row per layout from the JSON lines that carry "run" and "layout"
import json, sys
rows = {}
for path in sys.argv[1:]:
    for line in open(path):
        if line.startswith("{"):
            j = json.loads(line)
            if "node" in j:
                rows.setdefault((j["layout"], j["stagger"]), {}).setdefault(j["run"], []).append(j)
print(f"{'layout':18} {'stagger':>7} {'runs':>4} {'early':>5} {'late':>5} {'query':>5} {'samples':>7}")
for (layout, stagger), runs in rows.items():
    ok = lambda key: sum(all(len(ns) == 3 and set(n["others"]) <= set(n[key]) for n in ns) for ns in runs.values())
    print(f"{layout:18} {stagger:>7} {len(runs):>4} {ok('early'):>5} {ok('late'):>5} {ok('query'):>5} {ok('data'):>7}")
PY

link() { # NODE BRIDGE ADDRESS DEVICE
  ip link add dev "v$1$4" netns "$TAG-hub" type veth peer name "$4" netns "$TAG-$1" &&
  ip -n "$TAG-hub" link set "v$1$4" master "br$2" up &&
  ip -n "$TAG-$1" addr add "$3/24" dev "$4" && ip -n "$TAG-$1" link set "$4" up &&
  ip -n "$TAG-$1" link set lo up || { echo "$0: cannot link $1 to br$2" >&2; exit 3; }
}
build() { # LAYOUT: fresh namespaces; bridges br0, br1, br2 are networks 10.66, 10.67, 10.68
  local n b
  for n in "${NS[@]}"; do ip netns add "$TAG-$n" || { echo "$0: cannot make namespace $TAG-$n" >&2; exit 3; }; done
  for b in 0 1 2; do
    { ip -n "$TAG-hub" link add "br$b" type bridge && ip -n "$TAG-hub" link set "br$b" up; } ||
      { echo "$0: cannot make bridge br$b" >&2; exit 3; }
  done
  if [ "$1" = two-routers ]; then  # R1 on networks 1 and 3, R2 on networks 2 and 3
    link r1 0 10.66.0.254 eth0; link r1 2 10.68.0.1 eth1
    link r2 1 10.67.0.254 eth0; link r2 2 10.68.0.2 eth1
  else                             # one router on networks 1 and 2 (r2 stays empty)
    link r1 0 10.66.0.254 eth0; link r1 1 10.67.0.254 eth1
  fi
  link a 0 10.66.0.2 eth0; link b 0 10.66.0.3 eth0; link c 1 10.67.0.2 eth0
  for n in r1 r2; do ip netns exec "$TAG-$n" sysctl -qw net.ipv4.ip_forward=0; done
}
N1='["tcp/10.66.0.254:7447"]' N2='["tcp/10.67.0.254:7447"]'

now() { date +%s.%N; }
plus() { awk -v a="$1" -v b="$2" 'BEGIN { printf "%.3f", a + b }'; }
start() { # NAMESPACE OUTFILE ARGS...
  local ns="$1" out="$2"; shift 2
  ip netns exec "$TAG-$ns" "$PY" "$TMP/probe.py" "$@" >"$out" 2>"$out.err" &
  PIDS+=($!)
}
ALL=()
for LAYOUT in ${LAYOUTS//,/ }; do
  teardown; build "$LAYOUT"
  case "$LAYOUT" in
    clients) A=(client '[]' "$N1") B=(client '[]' "$N1") C=(client '[]' "$N2") ;;
    peers) A=(peer '["tcp/10.66.0.2:7447"]' "$N1")
           B=(peer '["tcp/10.66.0.3:7447"]' '["tcp/10.66.0.254:7447","tcp/10.66.0.2:7447"]')
           C=(client '[]' "$N2") ;;
    peers-one-router|peers-split) A=(peer '["tcp/10.66.0.2:7447"]' "$N1") B=(peer '["tcp/10.66.0.3:7447"]' "$N1")
                      C=(peer '["tcp/10.67.0.2:7447"]' "$N2") ;;
    two-routers) A=(client '[]' "$N1") B=(client '[]' "$N1") C=(client '[]' "$N2") ;;
  esac
  for ((k = 1; k <= RUNS; k++)); do
    T0=$(now)
    M=$(plus "$T0" "$(awk -v s="$STAGGER" 'BEGIN { print 1 + 2 * s + 6 }')") E=$(plus "$M" 4)
    PIDS=() RL_LABEL="{\"layout\": \"$LAYOUT\", \"stagger\": $STAGGER, \"run\": $k}"
    export RL_LABEL
    if [ "$LAYOUT" = two-routers ]; then
      start r1 "$TMP/R1" R1 router '["tcp/10.66.0.254:7447","tcp/10.68.0.1:7447"]' '[]' "$M" "$E"
      start r2 "$TMP/R2" R2 router '["tcp/10.67.0.254:7447","tcp/10.68.0.2:7447"]' '["tcp/10.68.0.1:7447"]' "$M" "$E"
    else
      RX='{}'
      [ "$LAYOUT" = peers-split ] &&
        RX='{"gateway": {"south": [{"filters": [{"interfaces": ["eth0"]}]}, {"filters": [{"interfaces": ["eth1"]}]}]}}'
      start r1 "$TMP/R1" R router '["tcp/10.66.0.254:7447","tcp/10.67.0.254:7447"]' '[]' "$M" "$E" "" "$RX"
      : >"$TMP/R2"; : >"$TMP/R2.err"
    fi
    sleep 1
    start a "$TMP/A" A "${A[@]}" "$M" "$E" B,C
    sleep "$STAGGER"
    start b "$TMP/B" B "${B[@]}" "$M" "$E" A,C
    sleep "$STAGGER"
    start c "$TMP/C" C "${C[@]}" "$M" "$E" A,B
    wait "${PIDS[@]}"
    PIDS=()
    out="$TMP/run-$LAYOUT-$k"
    for f in R1 R2 A B C; do
      [ -s "$TMP/$f.err" ] && sed "s/^/# $f stderr: /" "$TMP/$f.err" | tail -n 3 >&2
      [ -s "$TMP/$f" ] && cat "$TMP/$f"
    done | tee "$out"
    ALL+=("$out")
  done
done
"$PY" "$TMP/summary.py" "${ALL[@]}"
