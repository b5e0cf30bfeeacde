#!/usr/bin/env bash
# The rcdpr nodes and the simulated drivers in one container (the image's default command):
# feasibility node, planner node, executor node, simulated pulley and winch drivers, each its
# own process, started by `rcdpr bringup --with-drivers`; their output prefixed with [nodes]. When the winch driver is matched to the
# executor's streams (streamed poses are volatile: a task started before would lose them) the
# file $RCDPR_READY is created; compose's healthcheck and `make docker-test` wait for it.
# SIGTERM/SIGINT (`docker stop`) stops all of them (the executor closes its bag); when one exits
# on its own the others are stopped and its status is returned.
#
# Environment: RCDPR_CELL (the robot of all five nodes: a problem YAML, e.g. /cells/my.yaml in
# the mounted cells directory, or a bundled case; default $RCDPR_DEMO_CASE or tubular-outer),
# RCDPR_DEMO_RATE (streaming rate [Hz], 100.0), RCDPR_DATA (/data: maps/ and bags/ below it),
# RCDPR_READY (/tmp/rcdpr-nodes-ready).
# Runs inside scripts/rcdpr-env (the image's entry point).
set -uo pipefail
CASE="${RCDPR_CELL:-${RCDPR_DEMO_CASE:-tubular-outer}}"
RATE="${RCDPR_DEMO_RATE:-100.0}"
DATA="${RCDPR_DATA:-/data}"
READY="${RCDPR_READY:-/tmp/rcdpr-nodes-ready}"
mkdir -p "$DATA/maps" "$DATA/bags"
rm -f "$READY"
export PYTHONUNBUFFERED=1

prefix() {  # prefix NAME: copy stdin to stdout as "[NAME] line"; mark readiness
    local line
    while IFS= read -r line; do
        printf '[%s] %s\n' "$1" "$line"
        case "$line" in *"sim winch driver connected"*) : >"$READY" ;; esac
    done
}
PIDS=()
start() {  # start NAME CMD...
    local name="$1"; shift
    "$@" > >(prefix "$name") 2>&1 &
    PIDS+=("$!")
}
stop_all() {
    local pid
    for pid in "${PIDS[@]}"; do kill -TERM "$pid" 2>/dev/null; done
    for _ in $(seq 100); do
        local alive=0
        for pid in "${PIDS[@]}"; do kill -0 "$pid" 2>/dev/null && alive=1; done
        [ "$alive" = 0 ] && return
        sleep 0.1
    done
    for pid in "${PIDS[@]}"; do kill -KILL "$pid" 2>/dev/null; done
}
trap 'echo "nodes: stopping"; stop_all; wait; exit 0' TERM INT

echo "nodes: robot $CASE, rate $RATE Hz, ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-0}, maps in $DATA/maps, bags in $DATA/bags"
# --robot: all five nodes on the cell's robot, its directory in data_dirs (the task may name
# files beside it); the other values are the packaged parameter file's defaults
start nodes rcdpr bringup --robot "$CASE" --with-drivers --stop-timeout 6 \
    -p "feasibility_node.cache_dir=$DATA/maps" -p "planner_node.cache_dir=$DATA/maps" \
    -p "rcdpr_executor.bag_dir=$DATA/bags" -p "rcdpr_executor.rate=$RATE"

wait -n "${PIDS[@]}"
rc=$?
echo "nodes: a node exited with status $rc; stopping the others" >&2
stop_all
wait
exit $(( rc ? rc : 1 ))
