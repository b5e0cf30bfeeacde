#!/usr/bin/env bash
# `make demo`: the whole job end to end on the bundled case study (runs after `make setup`).
#
#   feasibility node + planner node + executor node + simulated pulley and winch drivers,
#   each its own process (`rcdpr bringup --with-drivers`), all on loopback (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST) in a
#   private ROS_DOMAIN_ID; the cell controller (a separate process) asks the planner for the
#   plan of `tubular-outer`, sends it to the executor, which records the task as a rosbag2
#   bag; `rcdpr report` turns the bag into a PNG. Everything goes to out/demo/.
#
# Environment overrides: RCDPR_DEMO_CASE (tubular-outer), RCDPR_DEMO_OBJECTIVE,
# RCDPR_DEMO_RATE (streaming rate [Hz], 100.0), RCDPR_DEMO_OUT (out/demo),
# RCDPR_DEMO_PLANNER, RCDPR_DEMO_H1 / RCDPR_DEMO_H2 (Step VII thresholds) (these four default
# to the planning defaults, rcdpr.planning.settings.PlanSettings),
# RCDPR_DEMO_SUPPORTS (offset dx,dy,dz [m] of the supports declared along the path, 0,0,0.3),
# RCDPR_DEMO_CACHE (map store; default the one of `rcdpr map` / `rcdpr plan`: $RCDPR_CACHE or
# ~/.cache/rcdpr/maps, so a map either computed is reused here and the other way round),
# ROS_DOMAIN_ID (default: a free id of 215..232, see scripts/ros-domain.sh).
# Every process started here is stopped on exit, error or Ctrl-C.
set -eo pipefail
t_start=$(date +%s)
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
ENV="$root/scripts/rcdpr-env"
CASE="${RCDPR_DEMO_CASE:-tubular-outer}"
# The planning defaults (the paper's procedure, Steps VII-X with the case study's thresholds)
# are PlanSettings' (rcdpr.planning.settings), read from the library, on the calibrated
# reconstruction (docs/reconstruction.md); the exact planner is one variable away:
# RCDPR_DEMO_PLANNER=exact.
read -r OBJECTIVE PLANNER H1 H2 < <("$ENV" python -c 'from rcdpr.planning.settings import DEFAULTS as d
print(d.objective, d.planner, d.h1, d.h2)')
OBJECTIVE="${RCDPR_DEMO_OBJECTIVE:-$OBJECTIVE}"
PLANNER="${RCDPR_DEMO_PLANNER:-$PLANNER}"
H1="${RCDPR_DEMO_H1:-$H1}"
H2="${RCDPR_DEMO_H2:-$H2}"
RATE="${RCDPR_DEMO_RATE:-100.0}"
# where the platform can be supported during a reconfiguration that needs it: an overhead rail
# 0.3 m above the path the platform is hooked to (the cell controller declares one support above
# every path point; the executor goes to the nearest verified one and asks for its confirmation)
SUPPORTS="${RCDPR_DEMO_SUPPORTS:-0,0,0.3}"
OUT="${RCDPR_DEMO_OUT:-out/demo}"
# the store directory is chosen in one place: rcdpr.mapping.store.default_root
CACHE="${RCDPR_DEMO_CACHE:-$("$ENV" python -c 'from rcdpr.mapping.store import default_root
print(default_root())')}"
mkdir -p "$OUT/logs" "$OUT/bags" "$CACHE"
OUT="$(cd "$OUT" && pwd)"
CACHE="$(cd "$CACHE" && pwd)"
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
unset ROS_LOCALHOST_ONLY
# a private domain id in 215..232, locked while the demo runs (scripts/ros-domain.sh says why
# these ids: their DDS ports miss the kernel's ephemeral ports; the tests use 1..100)
# shellcheck source=scripts/ros-domain.sh
. "$root/scripts/ros-domain.sh"
if [ -z "${ROS_DOMAIN_ID:-}" ]; then
    claim_ros_domain || { echo "demo: error: every ROS domain id in $RCDPR_DOMAIN_FIRST..$RCDPR_DOMAIN_LAST is held by another run; set ROS_DOMAIN_ID" >&2; exit 1; }
    ROS_DOMAIN_ID="$RCDPR_DOMAIN"
elif ! ros_domain_is_safe "$ROS_DOMAIN_ID"; then
    echo "demo: warning: ROS_DOMAIN_ID=$ROS_DOMAIN_ID is outside 0..101 and 215..232; its DDS ports may collide with ephemeral ports (scripts/ros-domain.sh)" >&2
fi
export ROS_DOMAIN_ID
export PYTHONUNBUFFERED=1

PIDS=()
NAMES=()
start() {  # start NAME CMD...: a background process logging to $OUT/logs/NAME.log
    local name="$1"; shift
    "$ENV" "$@" >"$OUT/logs/$name.log" 2>&1 &
    PIDS+=("$!"); NAMES+=("$name")
}
cleanup() {
    local rc=$?
    trap - EXIT INT TERM
    local i pid
    # SIGTERM, not SIGINT: background jobs of a non-interactive shell start with SIGINT
    # ignored; rclpy handles SIGTERM like SIGINT (clean shutdown, the executor closes its bag)
    for pid in "${PIDS[@]}"; do kill -TERM "$pid" 2>/dev/null || true; done
    for _ in $(seq 50); do
        local alive=0
        for pid in "${PIDS[@]}"; do kill -0 "$pid" 2>/dev/null && alive=1; done
        [ "$alive" = 0 ] && break
        sleep 0.1
    done
    for i in "${!PIDS[@]}"; do
        if kill -0 "${PIDS[$i]}" 2>/dev/null; then
            echo "demo: ${NAMES[$i]} did not stop on SIGTERM; killing it" >&2
            kill -KILL "${PIDS[$i]}" 2>/dev/null || true
        fi
    done
    wait 2>/dev/null || true
    exit "$rc"
}
trap cleanup EXIT
trap 'echo; echo "demo: interrupted" >&2; exit 130' INT TERM

echo "demo: the whole job on a bundled case: the feasibility, planner and executor nodes and"
echo "      simulated pulley and winch drivers start (a process each); a cell controller process"
echo "      asks the planner for a plan, has the executor run it and record a ros2 bag, and"
echo "      'rcdpr report' draws the bag. Each process writes its output to its log (below)."
echo "demo: case $CASE, objective $OBJECTIVE ($PLANNER planner, h1=$H1 h2=$H2), rate $RATE Hz," \
    "ROS_DOMAIN_ID=$ROS_DOMAIN_ID"
echo "demo: output in $OUT (logs in $OUT/logs, map cache $CACHE)"
# the five nodes (feasibility, planner, executor, simulated pulley and winch drivers): one
# `rcdpr bringup`, each node's output in $OUT/logs/<node>.log
# (--robot: all five on the case's robot; the other values are the packaged file's defaults)
start bringup rcdpr bringup --robot "$CASE" --with-drivers --log-dir "$OUT/logs" \
    --stop-timeout 3 -p "feasibility_node.cache_dir=$CACHE" -p "planner_node.cache_dir=$CACHE" \
    -p "rcdpr_executor.bag_dir=$OUT/bags" -p "rcdpr_executor.rate=$RATE" \
    -p "rcdpr_sim_winch_driver.stream_rate=$RATE"

# streamed poses are volatile: wait until the winch driver is matched to the executor's streams
for _ in $(seq 600); do
    grep -q "sim winch driver connected" "$OUT/logs/rcdpr_sim_winch_driver.log" 2>/dev/null && break
    sleep 0.1
done
grep -q "sim winch driver connected" "$OUT/logs/rcdpr_sim_winch_driver.log" \
    || echo "demo: warning: the winch driver is not connected to the executor yet" >&2

t0=$(date +%s)
echo "demo: planning (a map not yet in the store is computed first, and the first run after a"
echo "      clone compiles the numba kernels, ~1 min; later runs reuse both) ..."
# the terminal shows the cell controller's requests, plan and summary and each step's start;
# its once-a-second progress lines are only in its log
progress() {
    sed -u -E -e '/ point [0-9]+\/[0-9]+: (moving|waiting for ack|reconfiguring)$/d' \
        -e 's/^\[INFO\] \[[0-9.]+\] \[rcdpr_cell_controller\]: /cell controller: /'
}
set +e
"$ENV" python -m rcdpr_planner.cell_controller --case "$CASE" --objective "$OBJECTIVE" \
    --planner "$PLANNER" --h1 "$H1" --h2 "$H2" \
    --task-id "demo-$(date +%Y%m%d-%H%M%S)" --rate "$RATE" --out "$OUT" \
    --supports-along-path "$SUPPORTS" \
    2>&1 | tee "$OUT/logs/cell_controller.log" | progress
cc=${PIPESTATUS[0]}
set -e
if [ "$cc" = 130 ]; then
    echo "demo: interrupted (the running task was cancelled)" >&2
    exit 130
fi
if [ "$cc" != 0 ]; then
    echo "demo: the cell controller failed (exit $cc); see $OUT/logs/" >&2
    for f in "$OUT"/logs/*.log; do echo "---- $(basename "$f") (last lines)"; tail -n 5 "$f"; done >&2
    exit 1
fi
# where the map came from: the planner's answer (in the store before the request, or computed
# by the feasibility node and stored), with its file in the map store
"$ENV" python -c 'import json, sys
s = json.load(open(sys.argv[1]))
how = "cache hit" if s.get("map_from_cache") else "computed and stored at"
print("demo: map:", how, sys.argv[2] + "/" + str(s.get("map_id")) + ".h5")' \
    "$OUT/summary.json" "$CACHE"
bag="$("$ENV" python -c 'import json,sys; print(json.load(open(sys.argv[1]))["bag_path"])' \
    "$OUT/summary.json")"
echo "demo: writing the report of $bag"
"$ENV" rcdpr report "$bag" --out "$OUT" | tee "$OUT/logs/report.log"
sleep 5.5   # one more stats period of the winch driver
winch="$(grep 'winch stats' "$OUT/logs/rcdpr_sim_winch_driver.log" | tail -n 1 | sed 's/.*winch stats: //')"
runtime="$(grep 'task done:' "$OUT/logs/rcdpr_executor.log" | tail -n 1 \
    | sed -E 's/.*run_time_s=([0-9.]+) motion_time_s=([0-9.]+) reconfiguration_time_s=([0-9.]+).*/\1 s (motion \2 s planned, reconfigurations \3 s)/')"
# continuity and supports, read with stock rosbags only: the largest step between consecutive
# cable set-points against v_max x 2 ticks + 1 mm, where the platform was during each pulley move
rest="$("$ENV" python scripts/check_bag_continuity.py "$bag" || true)"
echo "================================================================================"
echo "demo finished in $(( $(date +%s) - t_start )) s (from the plan request on: $(( $(date +%s) - t0 )) s)"
echo "  bag          : $bag"
echo "  plan         : $OUT/plan.json, $OUT/plan.yaml"
echo "  summary      : $OUT/summary.json"
echo "  plots        : $(head -n 1 "$OUT/logs/report.log" | sed 's/  (.*//')"
echo "  winch driver : $winch"
echo "  run time     : $runtime"
echo "  continuity   : $rest"
echo "  logs         : $OUT/logs/"
echo "================================================================================"
