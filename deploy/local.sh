#!/usr/bin/env bash
# Run a whole DIAS swarm on this machine over Zenoh on loopback: one field, one
# recorder and one process per robot. It writes the run as a run file, OUT/run.toml,
# and hands it to dias-launch, which starts everything, waits for the run to end,
# scores it from the recording alone (dias-report), even when robots were lost
# (result.json lists them under robots_lost), and stops every process it started, on
# success, failure or Ctrl-C. `dias-launch OUT/run.toml` runs the same run again.
#
# Exit status: 0 the run was scored (result.json written; lost robots are listed)
#              1 it could not be: every robot was lost, or the recording is
#                incomplete (the recorder died)
#              2 bad input (checked before anything starts)
#              130/143 interrupted by SIGINT/SIGTERM  Every run gets a fresh CA and one
# certificate per process, so the sessions use mutual TLS and the access rules of
# docs/security.md; --insecure runs on plain TCP instead.
set -uo pipefail

usage() {
  cat <<'USAGE'
usage: deploy/local.sh [scenario options] [algorithm options] [--out DIR] [--run NAME]

Starts dias-fieldsim, dias-recorder and N dias-agent processes on 127.0.0.1,
waits for the run to finish, then writes DIR/result.json (the same schema as
dias-sim), DIR/run.png, the recording DIR/run.mcap and each process's log in
DIR/logs/. The run is written as a run file, DIR/run.toml, and started by
dias-launch (dias-launch DIR/run.toml runs it again; docs/runtime.md).

scenario (as dias-sim):  --set NAME --trial K | --scenario FILE | --random-sources M
                         --robots N  --seed S
algorithm (as dias-sim): --policy NAME  --max-iters N  -p NAME=VALUE  --found-rule RULE  --stop RULE  --preset NAME
                         --sync lockstep|async  async: each robot on its own clock with
                                        --period, or without it replaying the seeded
                                        schedule, the same run as dias-sim --sync async
robustness:              --loss P  --loss-seed S  --loss-kinds K,K  --loss-burst ENTER,LEAVE
                         --loss-outage A,B,T0,T1   (seeded loss, as dias-sim)
robots:                  --body NAME  the robot each agent drives (dias-agent --body: a built-in,
                                        a plug-in or a module on PYTHONPATH; default sim)
                         --body ros2  also starts one simulated ROS 2 robot per agent
                                        (dias-ros2-robot), which its agent drives over
                                        rmw_zenoh's wire format (docs/ros2.md)
                         --ros-drive unicycle  differential-drive robots: the robots get
                                        --kinematics unicycle, the agents --ros-drive unicycle
                         --ros-robot "ARGS"  extra dias-ros2-robot arguments for every robot,
                                        e.g. "--max-speed 0.2 --max-accel 0.5 --sensor-lag 2"
faults:                  --robot I "ARGS"  extra dias-agent arguments for robot I alone, e.g. a
                                        fault-injecting transport (tests/faulty_transport.py);
                                        repeatable
pace:                    --period SECONDS  each robot's iteration lasts at least this long,
                         as on robots whose controllers run at a fixed rate (default 0;
                         with --view 0.25, four iterations a second, to be watched)
security:                default: mutual TLS with a fresh CA in DIR/certs (dias-certs) and
                         the access rules of docs/security.md
                         --certs CERTS  use these certificates instead of fresh ones
                         --insecure     plain TCP, no certificates: anyone on the machine
                                        can read and forge the run's messages
                         --port P       the field's port, where everyone joins (default: free)
ROS 2 view:              --ros2-view [HOST:]PORT  the recorder publishes the run under /dias
                                        (rviz2: MarkerArray, OccupancyGrid) as a ROS 2 router
                                        on HOST:PORT (HOST 127.0.0.1 unless given; docs/ros2.md)
live view:               --view [HOST:]PORT  the recorder serves the run live: Foxglove connects
                                        to ws://HOST:PORT, a browser opens http://HOST:PORT/
                                        (HOST 127.0.0.1 unless given; docs/viewing.md);
                                        the robots start once a viewer has subscribed
                         --no-wait      with --view, start at once
output:                  --out DIR   (default runs/local-<run>; inside a Python project
                                      ~/.local/share/dias/runs/local-<run>)
                         --run NAME  (default local-<pid>; the Zenoh key prefix dias/NAME/)
                         --start-timeout SECONDS (default 30)
                         --min-robots K  after the start timeout, go on with K robots or more
                                     (dias-agent --min-robots; default: wait for all)
                         --quiet     no progress bar and no notes (errors only)
                         --no-figure no run.png (the result and the recording only)
environment:             DIAS_BIN: folder of the dias-* commands (default: where dias-agent is on PATH)

exit status: 0 scored (lost robots are listed in result.json), 1 every robot lost or the
             recording incomplete, 2 bad input, 130/143 interrupted

example: deploy/local.sh --set paper3 --trial 7 --seed 1 --out runs/zenoh-t7
USAGE
}

die() { echo "local.sh: error: $*" >&2; exit 2; }

SCEN=() ALGO=() FIELD_EXTRA=() AGENT_EXTRA=() RECORDER_EXTRA=()
declare -A ROBOT_EXTRA=()
BODY=sim ROS_ROBOT=() ROS_DRIVE=holonomic ROS2_VIEW=""
OUT="" RUN="local-$$" QUIET=0 NO_FIGURE=0 TIMEOUT=30 SECURE=1 GIVEN_CERTS="" PORT="" VIEW=0 PERIOD="" SYNC=""
while [ $# -gt 0 ]; do
  case "$1" in
    -h|--help) usage; exit 0 ;;
    --set|--trial|--scenario|--random-sources|--robots|--seed)
      [ $# -ge 2 ] || die "$1 needs a value"; SCEN+=("$1" "$2"); shift 2 ;;
    --policy|--max-iters|--found-rule|--stop|--preset)
      [ $# -ge 2 ] || die "$1 needs a value"; ALGO+=("$1" "$2"); shift 2 ;;
    -p|--param)
      [ $# -ge 2 ] || die "$1 needs a value"; ALGO+=("$1" "$2")
      case "$2" in
        found_radius=*) FIELD_EXTRA+=(--found-radius "${2#found_radius=}") ;;
        sync=*) SYNC="${2#sync=}" ;;
      esac
      shift 2 ;;
    --sync) [ $# -ge 2 ] || die "--sync needs a value"; SYNC="$2"; shift 2 ;;
    --loss|--loss-seed|--loss-kinds|--loss-burst|--loss-outage|--body)
      [ $# -ge 2 ] || die "$1 needs a value"; AGENT_EXTRA+=("$1" "$2")
      [ "$1" = --body ] && BODY="$2"
      shift 2 ;;
    --ros-drive)
      [ $# -ge 2 ] || die "$1 needs a value"
      case "$2" in holonomic|unicycle) ROS_DRIVE="$2" ;; *) die "--ros-drive must be holonomic or unicycle, got '$2'" ;; esac
      shift 2 ;;
    --ros-robot) [ $# -ge 2 ] || die "$1 needs a value"; read -ra MORE <<< "$2"; ROS_ROBOT+=("${MORE[@]}"); shift 2 ;;
    --robot)
      [ $# -ge 3 ] || die "--robot needs a robot id and its arguments"
      case "$2" in *[!0-9]*|"") die "--robot: robot id must be a number, got '$2'" ;; esac
      ROBOT_EXTRA[$2]="${ROBOT_EXTRA[$2]:-} $3"; shift 3 ;;
    --period) [ $# -ge 2 ] || die "--period needs a value"; PERIOD="$2"; shift 2 ;;
    --out) [ $# -ge 2 ] || die "--out needs a value"; OUT="$2"; shift 2 ;;
    --run) [ $# -ge 2 ] || die "--run needs a value"; RUN="$2"; shift 2 ;;
    --start-timeout) [ $# -ge 2 ] || die "--start-timeout needs a value"; TIMEOUT="$2"; shift 2 ;;
    --min-robots) [ $# -ge 2 ] || die "--min-robots needs a value"; AGENT_EXTRA+=("$1" "$2"); shift 2 ;;
    --quiet) QUIET=1; shift ;;
    --no-figure) NO_FIGURE=1; shift ;;
    --insecure) SECURE=0; shift ;;
    --certs) [ $# -ge 2 ] || die "--certs needs a value"; GIVEN_CERTS="$2"; shift 2 ;;
    --port) [ $# -ge 2 ] || die "--port needs a value"; PORT="$2"; shift 2 ;;
    --view)
      [ $# -ge 2 ] || die "--view needs a value"
      case "${2##*:}" in *[!0-9]*|"") die "--view must be [HOST:]PORT, got '$2'" ;; esac
      [ "${2##*:}" -ge 1 ] && [ "${2##*:}" -le 65535 ] || die "--view: port must be in 1..65535"
      RECORDER_EXTRA+=(--view "$2"); VIEW=1; shift 2 ;;
    --no-wait) RECORDER_EXTRA+=(--no-wait); shift ;;
    --ros2-view)
      [ $# -ge 2 ] || die "--ros2-view needs a value"
      case "${2##*:}" in *[!0-9]*|"") die "--ros2-view must be [HOST:]PORT, got '$2'" ;; esac
      ROS2_VIEW="$2"; shift 2 ;;
    *) die "unknown option '$1' (see deploy/local.sh --help)" ;;
  esac
done

# A viewed run is paced so that a person can follow it, unless --period says otherwise.
[ -z "$PERIOD" ] && [ $VIEW = 1 ] && PERIOD=0.25
[ -n "$PERIOD" ] && AGENT_EXTRA+=(--period "$PERIOD")

ME=local.sh
# shellcheck source=deploy/swarm-lib.sh
. "$(dirname "${BASH_SOURCE[0]}")/swarm-lib.sh"
find_bin dias-launch dias-fieldsim dias-recorder dias-agent dias-report
if [ "$BODY" = ros2 ]; then
  find_bin dias-launch dias-fieldsim dias-recorder dias-agent dias-report dias-ros2-robot
  AGENT_EXTRA+=(--ros-drive "$ROS_DRIVE")
  ROS_ROBOT+=(--kinematics "$ROS_DRIVE")
else
  [ ${#ROS_ROBOT[@]} = 0 ] && [ "$ROS_DRIVE" = holonomic ] || die "--ros-drive and --ros-robot need --body ros2"
fi

N=$("$PY" -m fieldsim.cli_args "${SCEN[@]}") || exit 2
for i in "${!ROBOT_EXTRA[@]}"; do [ "$i" -lt "$N" ] || die "--robot $i: the run has $N robots"; done
# The run name names the output folder: checked before it is made (dias-launch checks every
# robot's options, with dias-agent --check, before it writes or starts anything).
WHY=$("$PY" -c 'import sys
from swarm.wire.keys import check_run_name
try: check_run_name(sys.argv[1])
except ValueError as e: print(e)' "$RUN") || exit 2
[ -z "$WHY" ] || die "--run: $WHY"
if [ "$BODY" = ros2 ]; then  # the simulated robots' options too
  "$BIN/dias-ros2-robot" --id 0 --run "$RUN" "${SCEN[@]}" "${ROS_ROBOT[@]}" --check --quiet || exit 2
fi
[ $SECURE = 0 ] && [ -n "$GIVEN_CERTS" ] && die "--certs and --insecure exclude each other"
if [ -n "$PORT" ]; then
  case "$PORT" in *[!0-9]*|"") die "--port must be a port number, got '$PORT'" ;; esac
  [ "$PORT" -ge 1 ] && [ "$PORT" -le 65535 ] || die "--port must be in 1..65535, got $PORT"
fi
[ -z "$GIVEN_CERTS" ] || [ -f "$GIVEN_CERTS/ca.pem" ] || die "--certs $GIVEN_CERTS: no ca.pem (make one with dias-certs)"
[ -n "$OUT" ] || OUT="$("$PY" -c 'from swarm.cliutil import runs_dir; print(runs_dir())')/$RUN"
[ -L "$OUT/logs" ] && die "$OUT/logs is a symbolic link: refusing to write the logs through it"
mkdir -p "$OUT" || die "cannot create $OUT"
[ $SECURE = 0 ] && echo "local.sh: warning: --insecure: plain TCP without certificates or access rules; anyone" \
  "who can reach 127.0.0.1 can read and forge this run's messages, take a robot's id (so" \
  "that robot refuses to start), ask the field anything and learn the scenario" >&2

# The run, as a run file (OUT/run.toml, to run it again: dias-launch OUT/run.toml), that
# dias-launch starts: the field, the recorder, then one agent (and one ROS 2 robot) per robot.
abs() { case "$1" in /*) printf '%s' "$1" ;; *) printf '%s/%s' "$PWD" "$1" ;; esac; }
q() { local s=${1//\\/\\\\}; s=${s//\"/\\\"}; printf '"%s"' "$s"; }
list() { local out="" a; for a in "$@"; do out+="${out:+, }$(q "$a")"; done; printf '[%s]' "$out"; }
SCHEME=tcp; [ $SECURE = 1 ] && SCHEME=tls
# 2N+1 free loopback ports: the field's, one per robot, then one per ROS 2 robot.
read -r -a PORTS <<<"$("$PY" -m swarm.ports "$((2 * N + 1))")"
[ -n "$PORT" ] && PORTS[0]=$PORT
SEED_EP="$SCHEME/127.0.0.1:${PORTS[0]}"
if [ -n "$ROS2_VIEW" ]; then
  case "$ROS2_VIEW" in *:*) ;; *) ROS2_VIEW="127.0.0.1:$ROS2_VIEW" ;; esac
  RECORDER_EXTRA+=(--ros2-listen "$SCHEME/$ROS2_VIEW")
fi
RUNFILE="$OUT/run.toml"
rm -f "$RUNFILE"
set -o noclobber  # the file is made new (O_EXCL): never written through a planted link
{
  echo "# written by deploy/local.sh"
  echo "run = $(q "$RUN")"
  echo "out = $(q "$(abs "$OUT")")"
  [ $SECURE = 0 ] && echo "insecure = true"
  [ -n "$GIVEN_CERTS" ] && echo "certs = $(q "$(abs "$GIVEN_CERTS")")"
  echo "[scenario]"
  for ((k = 0; k < ${#SCEN[@]}; k += 2)); do
    v="${SCEN[$((k + 1))]}"
    case "${SCEN[$k]}" in
      --scenario) echo "file = $(q "$(abs "$v")")" ;;
      --random-sources) echo "random_sources = $(q "$v")" ;;
      *) echo "${SCEN[$k]#--} = $(q "$v")" ;;
    esac
  done
  # the run's sync mode is the launcher's business too: an async field allows more lead
  if [ -n "$SYNC" ]; then printf '[algorithm]\nsync = %s\n' "$(q "$SYNC")"; fi
  echo "[swarm]"
  echo "start_timeout = $(q "$TIMEOUT")"
  echo "grace = 0.5"
  echo "[field]"
  echo "listen = $(list "$SEED_EP")"
  echo "args = $(list "${FIELD_EXTRA[@]}")"
  echo "[recorder]"
  echo "connect = $(list "$SEED_EP")"
  echo "args = $(list "${RECORDER_EXTRA[@]}")"
  echo "[robots]"
  echo "connect = $(list "$SEED_EP")"
  echo "args = $(list "${ALGO[@]}" "${AGENT_EXTRA[@]}")"
  for ((i = 0; i < N; i++)); do
    read -ra ONLY <<< "${ROBOT_EXTRA[$i]:-}"
    ROS=()
    if [ "$BODY" = ros2 ]; then  # robot i's ROS 2 side, on a network of its own
      ROS_EP="$SCHEME/127.0.0.1:${PORTS[$((N + i + 1))]}"
      ROS=(--ros-connect "$ROS_EP")
      echo "[[ros2_robot]]"
      echo "id = $i"
      echo "listen = $(list "$ROS_EP")"
      echo "connect = $(list "$SEED_EP")"
      echo "args = $(list "${ROS_ROBOT[@]}")"
    fi
    echo "[[robot]]"
    echo "id = $i"
    echo "listen = $(list "$SCHEME/127.0.0.1:${PORTS[$((i + 1))]}")"
    echo "args = $(list "${ROS[@]}" "${ONLY[@]}")"
  done
} > "$RUNFILE" || die "cannot write $RUNFILE"

LAUNCH=("$BIN/dias-launch" "$RUNFILE")
[ $QUIET = 1 ] && LAUNCH+=(--quiet)
[ $NO_FIGURE = 1 ] && LAUNCH+=(--no-figure)
exec "${LAUNCH[@]}"
