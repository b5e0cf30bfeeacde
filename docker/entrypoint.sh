#!/usr/bin/env bash
# Entry point of docker/Dockerfile: run the command inside the rcdpr environment
# (scripts/rcdpr-env: the venv with ROS 2 Jazzy, rcdpr_msgs from install/, DDS on loopback).
exec /opt/rcdpr/scripts/rcdpr-env "$@"
