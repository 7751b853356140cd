# Sourced by netns.sh: finding the dias commands, stopping what was started, waiting for
# the recorder and the robots, and scoring the recording (local.sh uses find_bin and say;
# dias-launch does the rest for it). The caller sets ME (its name, for messages), QUIET,
# OUT, PIDS (every process started) and defines die().

# BIN: the folder of the dias-* commands; PY: its Python. Arguments: the commands needed.
find_bin() {
  if [ -z "${DIAS_BIN:-}" ] && command -v dias-agent >/dev/null; then
    DIAS_BIN="$(dirname "$(command -v dias-agent)")"
  fi
  BIN="${DIAS_BIN:-}"
  [ -n "$BIN" ] || die "dias-agent is not on PATH: install the project (pip install -e .), activate its venv, or set DIAS_BIN"
  PY="$BIN/python3"; [ -x "$PY" ] || PY="$BIN/python"; [ -x "$PY" ] || PY=python3
  local cmd
  for cmd in "$@"; do
    [ -x "$BIN/$cmd" ] || die "$BIN/$cmd not found: install the project (pip install -e .) or set DIAS_BIN"
  done
}

say() { [ "$QUIET" = 1 ] || echo "$ME: $*" >&2; }

# SIGTERM to every process in PIDS, SIGKILL to those still there after 2 s.
stop_all() {
  local pid alive
  for pid in "${PIDS[@]}"; do kill -TERM "$pid" 2>/dev/null; done
  for _ in 1 2 3 4 5 6 7 8 9 10; do
    alive=0
    for pid in "${PIDS[@]}"; do kill -0 "$pid" 2>/dev/null && alive=1; done
    [ $alive = 0 ] && return
    sleep 0.2
  done
  for pid in "${PIDS[@]}"; do kill -KILL "$pid" 2>/dev/null; done
}

# Until the recorder RECORDER says it is subscribed (robots must not talk before that), at
# most 10 s; with a live view (argument 1) as long as it waits for a viewer, after saying
# where the view is.
await_recorder() {
  local i=0 told=0
  while [ "${1:-0}" = 1 ] || [ $i -lt 100 ]; do
    grep -q "recording" "$OUT/logs/recorder.log" 2>/dev/null && return
    kill -0 "$RECORDER" 2>/dev/null || { cat "$OUT/logs/recorder.log" >&2; wait "$RECORDER"; exit $?; }
    if [ $told = 0 ] && grep -q "live view at" "$OUT/logs/recorder.log" 2>/dev/null; then
      say "$(grep -h -m1 -o "live view at .*" "$OUT/logs/recorder.log")"
      told=1
    fi
    sleep 0.1
    i=$((i + 1))
  done
}

# Wait for every robot of AGENTS; FINISHED: the ids of those that ended well.
await_robots() {
  FINISHED=()
  local i
  for i in "${!AGENTS[@]}"; do
    if wait "${AGENTS[$i]}"; then
      FINISHED+=("$i")
    else
      echo "$ME: robot $i was lost: $(tail -n 1 "$OUT/logs/agent-$i.log")" >&2
    fi
  done
}

# The recorder exits by itself once every robot has left (a lingering one finishes its file
# on SIGTERM and exits 0); then score the recording whoever was lost, or fail: exit 1 when
# the recording is incomplete or every robot was lost. Argument: the caller's clean-up.
finish_run() {
  local REC_STATUS
  for _ in $(seq 50); do kill -0 "$RECORDER" 2>/dev/null || break; sleep 0.1; done
  "$1"
  wait "$RECORDER" 2>/dev/null
  REC_STATUS=$?
  wait 2>/dev/null
  if [ $REC_STATUS != 0 ]; then
    echo "$ME: error: recording incomplete: the recorder exited with status $REC_STATUS" \
      "($(tail -n 1 "$OUT/logs/recorder.log" 2>/dev/null))" >&2
    exit 1
  fi
  [ ${#FINISHED[@]} -gt 0 ] || { echo "$ME: error: every robot was lost" >&2; exit 1; }
  # dias-report fails (exit 1, "recording incomplete") if a robot that finished left no
  # finish event in the recording (the recorder died)
  local REPORT=(--out "$OUT" --finished "$(IFS=,; echo "${FINISHED[*]}")")
  [ "$QUIET" = 1 ] && REPORT+=(--quiet)
  [ "${NO_FIGURE:-0}" = 1 ] && REPORT+=(--no-figure)
  "$BIN/dias-report" "$OUT/run.mcap" "${REPORT[@]}"
}
