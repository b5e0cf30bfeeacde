#!/usr/bin/env bash
# One-command development environment for rcdpr: ROS 2 Jazzy from the PyPI wheels in .venv,
# rcdpr_msgs built with colcon, the core and the two ament_python packages installed editable.
#
# Idempotent: every step is skipped when its inputs (recorded as a hash in .venv/.rcdpr-stamps)
# have not changed, so a second run with nothing changed takes seconds and rebuilds nothing.
#
# Environment knobs: PYTHON (interpreter used to create the venv, default python3.11),
# VENV (default .venv), PIP_ARGS (extra pip arguments).
set -euo pipefail

root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
venv="${VENV:-$root/.venv}"
stamps="$venv/.rcdpr-stamps"
say() { printf '\033[1msetup:\033[0m %s\n' "$*"; }
die() { printf 'setup: error: %s\n' "$*" >&2; exit 1; }

# ---------------------------------------------------------------- prerequisites (fail fast)
python="${PYTHON:-}"
if [ -z "$python" ]; then
    for cand in python3.11 python3; do
        if command -v "$cand" >/dev/null 2>&1; then python="$cand"; break; fi
    done
fi
[ -n "$python" ] || die "no Python interpreter found. The ROS 2 Jazzy wheels need CPython 3.11: on Debian 12 'apt-get install python3 python3-venv' (Debian 12 ships 3.11), or set PYTHON=/path/to/python3.11."
pyver="$("$python" -c 'import sys, platform; print(platform.python_implementation(), "%d.%d" % sys.version_info[:2])' 2>/dev/null)" \
    || die "'$python' does not run."
[ "$pyver" = "CPython 3.11" ] || die "the ROS 2 Jazzy wheels are built for CPython 3.11 only, but '$python' is $pyver. Install CPython 3.11 (Debian 12: 'apt-get install python3 python3-venv') or point PYTHON at one, e.g. 'make setup PYTHON=/usr/bin/python3.11'."
"$python" -c 'import venv, ensurepip' 2>/dev/null || die "'$python' lacks the venv/ensurepip modules: on Debian 'apt-get install python3-venv'."
for tool in cmake:cmake cc:gcc c++:g++ make:make git:git; do
    cmd="${tool%%:*}"; pkg="${tool##*:}"
    command -v "$cmd" >/dev/null 2>&1 || die "'$cmd' is missing; building rcdpr_msgs needs it. On Debian: 'apt-get install $pkg' (or 'apt-get install build-essential cmake')."
done

mkdir -p "$(dirname "$venv")"
hash_of() { cat "$@" 2>/dev/null | sha256sum | cut -c1-16; }
stamp_ok() { [ -f "$stamps/$1" ] && [ "$(cat "$stamps/$1")" = "$2" ]; }
stamp_set() { mkdir -p "$stamps"; printf '%s' "$2" > "$stamps/$1"; }

# ---------------------------------------------------------------- venv + pinned packages
if [ ! -x "$venv/bin/python" ]; then
    say "creating $venv with $python ($pyver)"
    "$python" -m venv "$venv"
fi
vpy="$venv/bin/python"
req_hash="$(hash_of requirements.txt)"
if ! stamp_ok requirements "$req_hash"; then
    say "installing the pinned packages of requirements.txt (ROS 2 Jazzy wheels, build set, science stack)"
    "$vpy" -m pip install -q --disable-pip-version-check --upgrade pip
    # shellcheck disable=SC2086
    "$vpy" -m pip install -q --disable-pip-version-check ${PIP_ARGS:-} -r requirements.txt
    rm -f "$stamps/patch" "$stamps/msgs"  # new wheels arrive with unpatched CMake exports
    stamp_set requirements "$req_hash"
else
    say "pinned packages up to date"
fi

# ---------------------------------------------------------------- patch the wheels' CMake exports
# The wheels' *__rosidl_generator_pyExport.cmake files point at the wheel build machine's
# Python and numpy include directories; rewrite them to this venv's (re-runnable).
inc="$("$vpy" -c 'import sysconfig; print(sysconfig.get_paths()["include"])')"
npinc="$("$vpy" -c 'import numpy; print(numpy.get_include())')"
if ! stamp_ok patch "$req_hash" || grep -rlq '/opt/python/cp311-cp311' "$venv"/share/*/cmake/ 2>/dev/null; then
    say "patching the wheels' CMake exports for this venv"
    { grep -rl '/opt/python/cp311-cp311' "$venv"/share/*/cmake/ 2>/dev/null || true; } | while read -r f; do
        sed -i -e "s#/opt/python/cp311-cp311/lib/python3.11/site-packages/numpy/_core/include#${npinc}#g" \
               -e "s#/opt/python/cp311-cp311/include/python3.11#${inc}#g" "$f"
    done
    if grep -rlq '/opt/python/cp311-cp311' "$venv"/share/*/cmake/ 2>/dev/null; then
        die "some CMake exports still reference /opt/python/cp311-cp311: $(grep -rl '/opt/python/cp311-cp311' "$venv"/share/*/cmake/ | head -3)"
    fi
    stamp_set patch "$req_hash"
fi

# ---------------------------------------------------------------- rcdpr_msgs with colcon
msgs_hash="$(cd "$root" && { echo "$req_hash"; find rcdpr_msgs -type f | sort | xargs cat; } | sha256sum | cut -c1-16)"
if ! stamp_ok msgs "$msgs_hash" || [ ! -f "$root/install/rcdpr_msgs/share/rcdpr_msgs/package.xml" ]; then
    say "building rcdpr_msgs with colcon"
    (
        export AMENT_PREFIX_PATH="$venv" CMAKE_PREFIX_PATH="$venv"
        export PATH="$venv/bin:$PATH"
        "$venv/bin/colcon" --log-base "$root/log" build --base-paths "$root/rcdpr_msgs" \
            --build-base "$root/build" --install-base "$root/install" \
            --event-handlers console_start_end+ \
            --cmake-args -DPython3_EXECUTABLE="$vpy" -DBUILD_TESTING=OFF
    ) || die "colcon build of rcdpr_msgs failed (log in $root/log/latest_build)."
    stamp_set msgs "$msgs_hash"
else
    say "rcdpr_msgs up to date"
fi

# ---------------------------------------------------------------- the core and the ROS Python packages, editable
py_hash="$(hash_of pyproject.toml rcdpr_feasibility/setup.py rcdpr_feasibility/setup.cfg rcdpr_planner/setup.py rcdpr_planner/setup.cfg)"
if ! stamp_ok python "$py_hash"; then
    say "installing rcdpr (core), rcdpr_feasibility and rcdpr_planner in editable mode"
    "$vpy" -m pip install -q --disable-pip-version-check --no-deps --no-build-isolation \
        -e "$root" -e "$root/rcdpr_feasibility" -e "$root/rcdpr_planner"
    stamp_set python "$py_hash"
else
    say "rcdpr packages up to date"
fi

"$vpy" -m pip check -q >/dev/null 2>&1 || { "$vpy" -m pip check; die "pip check failed"; }
say "ready. Run things inside the environment with 'scripts/rcdpr-env <command>' or 'make shell'."
