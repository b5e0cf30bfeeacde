#!/usr/bin/env bash
# One task in its own container: the cell controller asks the planner node for the plan of
# $RCDPR_CELL, has the executor run it (the executor records the bag), then `rcdpr report`
# draws the bag. Same parameters and defaults as scripts/demo.sh (`make demo`); the nodes run
# elsewhere (docker/nodes.sh) in the same ROS_DOMAIN_ID.
#
# Environment: RCDPR_CELL (problem YAML, e.g. /cells/my.yaml, or bundled case; default
# $RCDPR_DEMO_CASE or tubular-outer; the nodes must run on the same), RCDPR_DEMO_OBJECTIVE,
# RCDPR_DEMO_PLANNER, RCDPR_DEMO_H1 / RCDPR_DEMO_H2 (unset: the option is left out, so the cell
# controller's default applies: rcdpr.planning.settings.PlanSettings'), RCDPR_DEMO_RATE
# (100.0), RCDPR_DEMO_SUPPORTS (0,0,0.3: supports declared along the path, as the demo),
# RCDPR_DATA (/data: summary, plan and report in demo/ below it).
set -eo pipefail
CASE="${RCDPR_CELL:-${RCDPR_DEMO_CASE:-tubular-outer}}"
DATA="${RCDPR_DATA:-/data}"
OUT="$DATA/demo"
mkdir -p "$OUT"
python -m rcdpr_planner.cell_controller --case "$CASE" \
    ${RCDPR_DEMO_OBJECTIVE:+--objective "$RCDPR_DEMO_OBJECTIVE"} \
    ${RCDPR_DEMO_PLANNER:+--planner "$RCDPR_DEMO_PLANNER"} \
    ${RCDPR_DEMO_H1:+--h1 "$RCDPR_DEMO_H1"} ${RCDPR_DEMO_H2:+--h2 "$RCDPR_DEMO_H2"} \
    --task-id "${RCDPR_DEMO_TASK_ID:-docker-$(date +%Y%m%d-%H%M%S)}" \
    --rate "${RCDPR_DEMO_RATE:-100.0}" --out "$OUT" \
    --supports-along-path "${RCDPR_DEMO_SUPPORTS:-0,0,0.3}"
bag="$(python -c 'import json,sys; print(json.load(open(sys.argv[1]))["bag_path"])' "$OUT/summary.json")"
rcdpr report "$bag" --out "$OUT"
