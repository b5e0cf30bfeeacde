# rcdpr with Docker Compose: the nodes and the simulated drivers in one container ("nodes",
# docker/nodes.sh), and (profile "demo") one task planned and executed by the cell controller in
# another ("task", docker/task.sh). `make docker-test` runs the same two containers with podman.
#
#   docker compose -f docker/compose.yaml up nodes                # the nodes + simulated drivers
#   docker compose -f docker/compose.yaml --profile demo up       # + one task
#   ROS_DOMAIN_ID=7 RCDPR_DATA_DIR=$PWD/out/docker docker compose -f docker/compose.yaml --profile demo up
#   RCDPR_CELLS_DIR=$PWD/my-cells RCDPR_CELL=/cells/my.yaml docker compose -f docker/compose.yaml --profile demo up
#
# Your own cell: RCDPR_CELLS_DIR (an absolute host directory; default: examples/cells of this
# checkout) is mounted read-only at /cells, and RCDPR_CELL names the problem YAML in it
# (/cells/my.yaml; its path and mesh files beside it) or a bundled case (default
# tubular-outer). Both containers use it: the nodes run on its robot, the task plans its path.
#
# podman-compose (1.6) ignores `ipc: host`: pass `--podman-run-args=--ipc=host` (docker/README.md).
#
# DDS stays on this host: host networking and IPC (Fast DDS uses shared memory between
# processes of one host, also across containers) with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST,
# and a domain of its own (ROS_DOMAIN_ID, default 42; 0-101 and 215-232 are safe).
# Maps (/data/maps), bags (/data/bags) and the task's summary/plan/report (/data/demo) land in
# RCDPR_DATA_DIR on the host (an absolute path; default: the named volume rcdpr-data).
x-rcdpr: &rcdpr
  image: rcdpr:jazzy
  build:
    context: ..
    dockerfile: docker/Dockerfile
  network_mode: host
  ipc: host
  environment:
    ROS_DOMAIN_ID: "${ROS_DOMAIN_ID:-42}"
    ROS_AUTOMATIC_DISCOVERY_RANGE: LOCALHOST
    RCDPR_CACHE: /data/maps
    RCDPR_CELL: "${RCDPR_CELL:-tubular-outer}"
  volumes:
    - "${RCDPR_DATA_DIR:-rcdpr-data}:/data"
    - "${RCDPR_CELLS_DIR:-../examples/cells}:/cells:ro"
  restart: "no"

services:
  nodes:
    <<: *rcdpr
    command: [bash, /opt/rcdpr/docker/nodes.sh]
    stop_grace_period: 20s
    healthcheck:  # ready when the winch driver is matched to the executor's streams
      test: [CMD, test, -f, /tmp/rcdpr-nodes-ready]
      interval: 2s
      timeout: 2s
      retries: 60
      start_period: 10s

  task:
    <<: *rcdpr
    profiles: [demo]
    depends_on:
      nodes:
        condition: service_healthy
    command: [bash, /opt/rcdpr/docker/task.sh]

volumes:
  rcdpr-data:
