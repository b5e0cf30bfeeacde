# rcdpr on a stock ROS 2 Jazzy image: rcdpr_msgs, rcdpr_feasibility and rcdpr_planner built
# with colcon from the apt ROS install, the ROS-free core `rcdpr` installed with pip.
#
#   docker build -f docker/Dockerfile -t rcdpr:jazzy .        (from the repository root)
#   docker compose -f docker/compose.yaml up
FROM ros:jazzy-ros-base

SHELL ["/bin/bash", "-o", "pipefail", "-c"]
ENV DEBIAN_FRONTEND=noninteractive \
    PIP_BREAK_SYSTEM_PACKAGES=1 \
    PIP_NO_CACHE_DIR=1 \
    PYTHONUNBUFFERED=1

# python3-numpy from apt (1.26 on noble) is the numpy the apt ROS message modules are built
# against; pip must keep it, hence the constraint below.
RUN apt-get update && apt-get install -y --no-install-recommends \
        python3-pip python3-numpy python3-scipy python3-yaml \
        ros-jazzy-std-srvs ros-jazzy-visualization-msgs ros-jazzy-sensor-msgs \
        ros-jazzy-shape-msgs ros-jazzy-geometry-msgs \
    && rm -rf /var/lib/apt/lists/*

WORKDIR /ws
# the core first (its dependencies change rarely: better layer caching)
COPY pyproject.toml README.md /ws/src/rcdpr/
COPY src /ws/src/rcdpr/src
RUN echo "numpy<2" > /tmp/constraints.txt \
    && pip3 install -c /tmp/constraints.txt /ws/src/rcdpr

# the ROS packages
COPY rcdpr_msgs /ws/src/rcdpr/rcdpr_msgs
COPY rcdpr_feasibility /ws/src/rcdpr/rcdpr_feasibility
COPY rcdpr_planner /ws/src/rcdpr/rcdpr_planner
RUN source /opt/ros/jazzy/setup.bash \
    && colcon build --merge-install \
        --packages-select rcdpr_msgs rcdpr_feasibility rcdpr_planner \
        --event-handlers console_direct- \
    && rm -rf build log

COPY docker/entrypoint.sh /entrypoint.sh
RUN chmod +x /entrypoint.sh
ENV RCDPR_CACHE=/data/maps
VOLUME ["/data"]
ENTRYPOINT ["/entrypoint.sh"]
CMD ["ros2", "run", "rcdpr_planner", "executor_node"]
