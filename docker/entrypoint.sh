#!/usr/bin/env bash
# Source ROS 2 Jazzy and the rcdpr workspace, then run the command (a node by default).
set -e
# shellcheck disable=SC1091
source /opt/ros/jazzy/setup.bash
# shellcheck disable=SC1091
source /ws/install/setup.bash
exec "$@"
