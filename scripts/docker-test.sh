#!/usr/bin/env bash
# `make docker-test`: build the container image of docker/Dockerfile with podman and run the
# demo across two containers, then check the result on the host.
#
#   1. tools     podman, runc and debootstrap; installed with apt-get when missing (as root)
#   2. base      a Debian 12 base image made with debootstrap (no registry needed); skipped when
#                $RCDPR_DOCKER_BASE already exists in podman's store
#   3. build     podman build of docker/Dockerfile with --build-arg BASE=$RCDPR_DOCKER_BASE
#                (the image runs scripts/setup.sh, like `make setup`; podman's layer cache makes
#                a rebuild with nothing changed take seconds; the build stage is kept as
#                $RCDPR_DOCKER_IMAGE-build so that `podman image prune` leaves that cache)
#   4. nodes     container 1: feasibility, planner, executor + simulated drivers
#                (docker/nodes.sh) on a user's cell mounted at /cells (RCDPR_CELL), waited
#                for until the winch driver is matched. The cell is not a bundled case: by
#                default the 12-cable cell of tests/cellutil.py (a YAML and its STL machine),
#                written into $RCDPR_DOCKER_OUT/cells; RCDPR_DOCKER_CELLS (a host directory) and
#                RCDPR_CELL (/cells/NAME.yaml) take another
#   5. task      container 2: the cell controller plans and executes one task on the same
#                cell, `rcdpr report` draws the bag (docker/task.sh)
#   6. check     on the host, with the host venv: the bag in the mounted volume opens with
#                rosbags (every topic has messages), `rcdpr report` decodes every message and
#                sees the task succeeded, the summary says succeeded on the mounted cell, the
#                task's PNG exists
#
# Both containers use the host network and IPC with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST (DDS
# never leaves loopback) and a private ROS_DOMAIN_ID in 215..232, locked with flock on
# /tmp/rcdpr-ros-domain-<id>.lock (the scheme of tests/rosutil.py, which uses 1..100), so
# parallel runs never share a domain. Containers are removed on exit, also on failure or Ctrl-C.
# The data volume is $RCDPR_DOCKER_OUT/data (maps are kept between runs like `make demo`'s
# cache; bags and the task output are fresh every run; RCDPR_DOCKER_COLD=1 drops the maps too).
#
# Environment: RCDPR_DOCKER_IMAGE (localhost/rcdpr:jazzy), RCDPR_DOCKER_BASE
# (localhost/debian:bookworm-min), RCDPR_DOCKER_OUT (out/docker-test), RCDPR_DOCKER_RUNTIME
# (/usr/sbin/runc when it exists), RCDPR_DEBIAN_MIRROR (http://deb.debian.org/debian),
# RCDPR_DOCKER_COLD, VENV (host venv whose python reads the bag, default .venv),
# RCDPR_DOCKER_CELLS / RCDPR_CELL (the mounted cell, above), and RCDPR_DEMO_* as in
# scripts/demo.sh (with the default cell: RCDPR_DEMO_H1 1, RCDPR_DEMO_H2 0.05, its 16 points).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
IMAGE="${RCDPR_DOCKER_IMAGE:-localhost/rcdpr:jazzy}"
BASE="${RCDPR_DOCKER_BASE:-localhost/debian:bookworm-min}"
OUT="${RCDPR_DOCKER_OUT:-$root/out/docker-test}"
MIRROR="${RCDPR_DEBIAN_MIRROR:-http://deb.debian.org/debian}"
mkdir -p "$OUT"
OUT="$(cd "$OUT" && pwd)"
DATA="$OUT/data"
say() { printf '\033[1mdocker-test:\033[0m %s\n' "$*"; }
die() { printf 'docker-test: error: %s\n' "$*" >&2; exit 1; }

# ---------------------------------------------------------------- phase timer and clean-up
ms() { echo $(( $(date +%s%N) / 1000000 )); }
secs() { printf '%d.%d' $(( $1 / 1000 )) $(( $1 % 1000 / 100 )); }  # secs MILLISECONDS
T0=$(ms)
PHASES=()
CURRENT=""
T_PHASE=""
phase() {  # phase NAME: end the running phase, start NAME
    local now; now=$(ms)
    [ -n "$CURRENT" ] && PHASES+=("$(printf '%-7s %7s s' "$CURRENT" "$(secs $(( now - T_PHASE )))")")
    CURRENT="$1"; T_PHASE="$now"
    [ -n "$1" ] && say "---- $1"
    return 0
}
NODES="rcdpr-test-nodes-$$"
TASK="rcdpr-test-task-$$"
STARTED=0
cleanup() {
    local rc=$?
    trap - EXIT INT TERM
    if [ "$STARTED" = 1 ]; then
        pm logs "$NODES" >"$OUT/nodes.log" 2>&1 || true
        pm rm -f -t 20 "$TASK" "$NODES" >/dev/null 2>&1 || true
    fi
    local failed="$CURRENT"
    phase ""
    echo "================================================================================"
    if [ "$rc" = 0 ]; then
        echo "docker-test passed in $(secs $(( $(ms) - T0 ))) s"
    else
        echo "docker-test FAILED (exit $rc) in phase '$failed'; logs in $OUT"
    fi
    local p; for p in "${PHASES[@]}"; do echo "  $p"; done
    echo "================================================================================"
    exit "$rc"
}
trap cleanup EXIT
trap 'echo "docker-test: interrupted" >&2; exit 130' INT TERM

# ---------------------------------------------------------------- 1. tools
phase tools
missing=()
command -v podman >/dev/null || missing+=(podman)
[ -n "${RCDPR_DOCKER_RUNTIME:-}" ] || [ -x /usr/sbin/runc ] || missing+=(runc)
command -v debootstrap >/dev/null || missing+=(debootstrap)
if [ "${#missing[@]}" -gt 0 ]; then
    if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
        say "installing ${missing[*]} with apt-get"
        apt-get update -q >"$OUT/apt.log" 2>&1 || { tail -5 "$OUT/apt.log"; die "apt-get update failed"; }
        DEBIAN_FRONTEND=noninteractive apt-get install -y -q "${missing[@]}" >>"$OUT/apt.log" 2>&1 \
            || { tail -5 "$OUT/apt.log"; die "apt-get install ${missing[*]} failed (log $OUT/apt.log)"; }
    else
        die "missing ${missing[*]}; install them (Debian: 'apt-get install podman runc debootstrap') or run as root with apt-get"
    fi
fi
RUNTIME="${RCDPR_DOCKER_RUNTIME:-/usr/sbin/runc}"
# podman's default ulimits cannot be set on these machines (setrlimit: Operation not permitted)
export CONTAINERS_CONF="$OUT/containers.conf"
printf '[containers]\ndefault_ulimits = []\n' >"$CONTAINERS_CONF"
pm() { podman --runtime "$RUNTIME" "$@"; }
say "$(podman --version), runtime $RUNTIME"

# ---------------------------------------------------------------- 2. base image
phase base
if pm image exists "$BASE"; then
    say "base image $BASE exists (cached)"
else
    command -v debootstrap >/dev/null || die "base image $BASE is missing and debootstrap is not installed"
    rootfs="$(mktemp -d "$OUT/rootfs.XXXXXX")"
    say "making $BASE with debootstrap (Debian 12 minbase from $MIRROR)"
    debootstrap --variant=minbase bookworm "$rootfs" "$MIRROR" >"$OUT/debootstrap.log" 2>&1 \
        || { rm -rf "$rootfs"; tail -5 "$OUT/debootstrap.log"; die "debootstrap failed (log $OUT/debootstrap.log)"; }
    tar -C "$rootfs" -c . | pm import - "$BASE" >>"$OUT/debootstrap.log" 2>&1
    rm -rf "$rootfs"
fi

# ---------------------------------------------------------------- 3. image build
phase build
build_args=(--network host -f docker/Dockerfile --ignorefile docker/Dockerfile.dockerignore
            --build-arg "BASE=$BASE")
# the registries are reached through this machine's CA certificates (not baked into the image)
if [ -n "${SSL_CERT_FILE:-}" ] && [ -f "$SSL_CERT_FILE" ]; then
    build_args+=(-v "$SSL_CERT_FILE:/run/host-ca.pem:ro")
fi
say "podman build -t $IMAGE (log: $OUT/build.log)"
previous="$(pm image inspect --format '{{.Id}}' "$IMAGE" 2>/dev/null || true)"
previous_stage="$(pm image inspect --format '{{.Id}}' "$IMAGE-build" 2>/dev/null || true)"
if ! pm build "${build_args[@]}" -t "$IMAGE" . >"$OUT/build.log" 2>&1; then
    tail -n 30 "$OUT/build.log" >&2
    die "the image build failed (log $OUT/build.log)"
fi
# tag the build stage (from the layer cache, seconds): untagged, `podman image prune` would
# delete it and the next build would run setup.sh again
pm build "${build_args[@]}" --target build -t "$IMAGE-build" . >"$OUT/build-stage.log" 2>&1 \
    || die "tagging the build stage failed (log $OUT/build-stage.log)"
# the images this build replaced (now untagged) go with their own layers, unless a container
# still uses them (after the tag above: the current build stage's layers stay); other dangling
# images on the machine are not ours to remove
current="$(pm image inspect --format '{{.Id}}' "$IMAGE")"
current_stage="$(pm image inspect --format '{{.Id}}' "$IMAGE-build")"
if [ -n "$previous" ] && [ "$previous" != "$current" ]; then
    pm rmi "$previous" >/dev/null 2>&1 && say "removed the previous $IMAGE (${previous:0:12})" || true
fi
if [ -n "$previous_stage" ] && [ "$previous_stage" != "$current_stage" ]; then
    pm rmi "$previous_stage" >/dev/null 2>&1 \
        && say "removed the previous $IMAGE-build (${previous_stage:0:12})" || true
fi
cached=$(grep -c -- '--> Using cache' "$OUT/build.log" || true)
say "built $IMAGE: ${current:0:12}," \
    "$(pm image inspect --format '{{.Size}}' "$IMAGE" | awk '{printf "%.0f MB", $1/1e6}'), $cached steps from the layer cache"

# ---------------------------------------------------------------- 4. nodes container
phase nodes
# shellcheck source=scripts/ros-domain.sh
. "$root/scripts/ros-domain.sh"
claim_ros_domain || die "no free ROS domain id in $RCDPR_DOMAIN_FIRST..$RCDPR_DOMAIN_LAST"
DOMAIN="$RCDPR_DOMAIN"
[ "${RCDPR_DOCKER_COLD:-0}" = 1 ] && rm -rf "$DATA/maps"
rm -rf "$DATA/bags" "$DATA/demo" "$OUT/host-report"
mkdir -p "$DATA"
venv="${VENV:-$root/.venv}"
hostenv=(env -u LD_LIBRARY_PATH -u _ROS_WHEELS_BOOTSTRAP_COMPLETE)  # no leak across venvs
CELLS="${RCDPR_DOCKER_CELLS:-}"
if [ -z "$CELLS" ]; then            # a user's own cell, not bundled: YAML + STL in a directory
    CELLS="$OUT/cells"
    rm -rf "$CELLS"
    "${hostenv[@]}" "$venv/bin/python" -c 'import sys; sys.path.insert(0, sys.argv[1]); from cellutil import write_cell12; write_cell12(sys.argv[2])' "$root/tests" "$CELLS" \
        || die "could not write the test cell into $CELLS (host venv $venv: run 'make setup')"
    export RCDPR_CELL="${RCDPR_CELL:-/cells/own-cell12.yaml}"
    export RCDPR_DEMO_H1="${RCDPR_DEMO_H1:-1}" RCDPR_DEMO_H2="${RCDPR_DEMO_H2:-0.05}"
fi
CELLS="$(cd "$CELLS" && pwd)"
CELL="${RCDPR_CELL:?RCDPR_CELL names the cell in RCDPR_DOCKER_CELLS, e.g. /cells/my.yaml}"
run_args=(--network host --ipc host -v "$DATA:/data" -v "$CELLS:/cells:ro"
          -e "RCDPR_CELL=$CELL"
          -e "ROS_DOMAIN_ID=$DOMAIN" -e ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST)
for v in RATE OBJECTIVE PLANNER H1 H2; do
    n="RCDPR_DEMO_$v"
    if [ -n "${!n:-}" ]; then run_args+=(-e "$n=${!n}"); fi
done
STARTED=1
say "ROS_DOMAIN_ID=$DOMAIN, data volume $DATA -> /data, cells $CELLS -> /cells, RCDPR_CELL=$CELL"
pm run -d --name "$NODES" "${run_args[@]}" "$IMAGE" >/dev/null
ready=0
for _ in $(seq 240); do
    # grep reads all of it: grep -q may close the pipe early (SIGPIPE: a failed pipeline)
    if pm logs "$NODES" 2>&1 | grep "sim winch driver connected" >/dev/null; then ready=1; break; fi
    [ "$(pm inspect --format '{{.State.Running}}' "$NODES")" = true ] || break
    sleep 0.5
done
if [ "$ready" != 1 ]; then
    pm logs "$NODES" 2>&1 | tail -n 30 >&2
    die "the nodes container did not get ready (winch driver not matched within 120 s)"
fi
say "nodes ready (container $NODES)"

# ---------------------------------------------------------------- 5. task container
phase task
set +e
pm run --name "$TASK" "${run_args[@]}" "$IMAGE" bash /opt/rcdpr/docker/task.sh 2>&1 \
    | tee "$OUT/task.log"
rc=${PIPESTATUS[0]}
set -e
pm logs "$NODES" >"$OUT/nodes.log" 2>&1 || true
if [ "$rc" != 0 ]; then
    tail -n 30 "$OUT/nodes.log" >&2
    die "the task container failed (exit $rc); logs in $OUT"
fi
pm stop -t 20 "$NODES" >/dev/null
pm logs "$NODES" >"$OUT/nodes.log" 2>&1 || true
grep -q "nodes: stopping" "$OUT/nodes.log" || die "the nodes container did not stop cleanly on SIGTERM"

# ---------------------------------------------------------------- 6. check on the host
phase check
grep -q "rcdpr bringup: robot $CELL" "$OUT/nodes.log" || die "the nodes did not run on $CELL (nodes.log)"
# the host's own environment reads the bag (not the image): its rosbags, and `rcdpr report`
"${hostenv[@]}" "$venv/bin/python" -c 'import rosbags' 2>/dev/null \
    || die "no host venv with rosbags at $venv to read the bag: run 'make setup' (or set VENV)"
bag="$("${hostenv[@]}" "$venv/bin/python" - "$DATA" "$CELL" <<'PY'
import json
import sys
from pathlib import Path

from rosbags.highlevel import AnyReader

data = Path(sys.argv[1])
summary = json.loads((data / "demo" / "summary.json").read_text())
if summary.get("case") != sys.argv[2]:
    sys.exit(f"docker-test: the task ran on {summary.get('case')!r}, not the cell {sys.argv[2]!r}")
if summary.get("outcome") != "succeeded":
    sys.exit(f"docker-test: the task did not succeed: {summary.get('outcome')} "
             f"{summary.get('error_msg', '')}")
bag = data / Path(summary["bag_path"]).relative_to("/data")  # /data/bags/<task> inside
with AnyReader([bag]) as reader:                               # rosbag2 metadata + MCAP
    counts = {c.topic: c.msgcount for c in reader.connections}
if not counts or min(counts.values()) == 0:
    sys.exit(f"docker-test: bag {bag} has a topic without messages: {counts}")
if not sorted((data / "demo").glob("*-report.png")):
    sys.exit("docker-test: the task container's rcdpr report wrote no PNG")
print(f"docker-test: task {summary['task_id']} on {summary['case']} succeeded, "
      f"{summary.get('steps_done')} steps; "
      f"bag opened on the host with rosbags: {sum(counts.values())} messages on "
      f"{len(counts)} topics ({', '.join(f'{t} {n}' for t, n in sorted(counts.items()))})",
      file=sys.stderr)
print(bag)
PY
)"
# every message decoded by the host's rcdpr (rcdpr.bag accepts Fast DDS's trailing padding),
# with the message definitions of this tree, the ones the image was built from (the host venv
# may belong to another checkout)
"${hostenv[@]}" RCDPR_MSGS_DIR="$root/rcdpr_msgs/msg" "$venv/bin/rcdpr" report "$bag" --out "$OUT/host-report" | tee "$OUT/host-report.log"
grep -q "succeeded" "$OUT/host-report.log" || die "the host's rcdpr report does not see a succeeded task"
phase ""
