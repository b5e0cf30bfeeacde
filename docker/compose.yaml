# The three rcdpr nodes, each in its own container, plus (profile "demo") the simulated
# drivers and the cell controller. DDS discovery stays on this host: host networking and IPC
# (Fast DDS shared memory) with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, and a private domain.
#
#   docker compose -f docker/compose.yaml up                      # the three nodes
#   docker compose -f docker/compose.yaml --profile demo up       # + drivers + one task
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
  volumes:
    - rcdpr-data:/data
  restart: "no"

services:
  feasibility:
    <<: *rcdpr
    command: [ros2, run, rcdpr_feasibility, feasibility_node, --ros-args,
              -p, "cache_dir:=/data/maps"]
  planner:
    <<: *rcdpr
    command: [ros2, run, rcdpr_planner, planner_node, --ros-args, -p, "cache_dir:=/data/maps"]
  executor:
    <<: *rcdpr
    command: [ros2, run, rcdpr_planner, executor_node, --ros-args,
              -p, "robot:=tubular-outer", -p, "bag_dir:=/data/bags", -p, "rate:=100.0"]

  pulley:
    <<: *rcdpr
    profiles: [demo]
    command: [ros2, run, rcdpr_planner, sim_pulley_driver, --ros-args, -p, "delay:=0.2"]
  winch:
    <<: *rcdpr
    profiles: [demo]
    command: [ros2, run, rcdpr_planner, sim_winch_driver, --ros-args,
              -p, "robot:=tubular-outer"]
  cell_controller:
    <<: *rcdpr
    profiles: [demo]
    depends_on: [feasibility, planner, executor, pulley, winch]
    command: [ros2, run, rcdpr_planner, cell_controller, --case, tubular-outer,
              --rate, "100.0", --out, /data/demo]

volumes:
  rcdpr-data:
