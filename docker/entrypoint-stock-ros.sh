#!/usr/bin/env bash
# Entry point of docker/Dockerfile.stock-ros: source ROS 2 Jazzy and the workspace, run the command.
set -e
# shellcheck disable=SC1091
source /opt/ros/jazzy/setup.bash
# shellcheck disable=SC1091
source /ws/install/setup.bash
exec "$@"
