# Parameters of the rcdpr nodes, one file for the whole bring-up:
#   stock install:  ros2 launch rcdpr_planner rcdpr.launch.py [params:=FILE] [with_executor:=true]
#   pip venv:       rcdpr bringup [--params FILE] [--with-executor]
#   (stock install without launch: ros2 run rcdpr_planner bringup --params FILE)
#   in a namespace: rcdpr bringup --namespace cell1 / ros2 launch ... namespace:=cell1
#   simulated drivers: rcdpr bringup --with-drivers / ros2 launch ... with_drivers:=true
# Every node reads its own section (ROS 2 parameter-file format); "/**/NAME" matches node NAME in
# any namespace (a plain "NAME" would match /NAME only). Units in the comments.
# An empty cache_dir means $RCDPR_CACHE or ~/.cache/rcdpr/maps. Give both nodes the same
# cache_dir on one machine; on two machines the planner receives the map arrays through the
# action (fetch_map: true).
/**/feasibility_node:
  ros__parameters:
    cache_dir: ""                    # persistent map cache (content-hash keyed HDF5 files)
    data_dirs: [""]                  # directories problem files named in goals may lie in
    robot_description: tubular-outer # robot YAML or bundled case for ROS-terms problems
    workers: 0                       # map-engine threads [-] (0 = all usable cores)
    chunk_size: 0                    # configurations per chunk [-] (0 = from the memory)
    max_queued_goals: 8              # goals waiting behind the running one [-]; more: BUSY
    metrics: ""                      # all | culled | "" = core default (rcdpr.mapping.engine.MapSettings)
    action_name: rcdpr/compute_feasibility_map  # the action served (the planner's feasibility_action)
    heartbeat_period: 0.5            # heartbeat on <action_name>/heartbeat [s]
    memory_budget: 0                 # [bytes] per map (0 = $RCDPR_MEMORY_BUDGET or RAM / 2)
    compute_timeout: 0.0             # deadline of one map computation [s] (0 = none)
    time_limit: 3600.0               # longest estimated map time admitted [s] (0 = no limit)
    progress_log_period: 10.0        # least time between two progress lines in the log [s]

/**/planner_node:
  ros__parameters:
    cache_dir: ""
    data_dirs: [""]
    robot_description: tubular-outer
    feasibility_action: rcdpr/compute_feasibility_map
    fetch_map: true                  # map arrays in the action result (no shared cache_dir)
    map_timeout: 600.0               # default max wait for a map [s]
    server_timeout: 10.0             # max wait for the feasibility action server [s]
    liveness_timeout: 3.0            # feasibility node dead after this long without heartbeat [s]
    frame_id: base
    max_maps_in_memory: 4            # [-]
    metrics: ""                      # must match the feasibility node (part of the map key)
    num_threads: 48                  # executor threads = concurrent requests served [-]
    verify_refine: 10                # samples per segment of the verification between points [-]
    allow_violations: false          # answer plans violated between points (else PLAN_VIOLATION)
    memory_budget: 0                 # [bytes] per stage (0 = $RCDPR_MEMORY_BUDGET or RAM / 2)
    selection_timeout: 0.0           # deadline of Step VII [s] (0 = none; past it: TIMEOUT)
    planner_timeout: 0.0             # deadline of the planner [s] (0 = none)
    verify_timeout: 0.0              # deadline of the verification [s] (0 = none)
    progress_log_period: 10.0        # least time between two progress lines in the log [s]

/**/rcdpr_executor:
  ros__parameters:
    robot: tubular-outer
    frame_id: base
    rate: 20.0                       # pose streaming rate [Hz]
    ack_timeout: 10.0                # wait for the pulley controllers [s]
    bag_dir: bags

/**/rcdpr_sim_pulley_driver:           # simulated pulley controllers (--with-drivers)
  ros__parameters:
    delay: 0.2                       # time one reconfiguration request takes [s]
    behaviour: ack                   # ack | fail | silent (reliability tests)

/**/rcdpr_sim_winch_driver:            # simulated winches checking the set-points (--with-drivers)
  ros__parameters:
    robot: tubular-outer             # must be the executor's robot
    report_period: 5.0               # period of the "winch stats" log line [s]
