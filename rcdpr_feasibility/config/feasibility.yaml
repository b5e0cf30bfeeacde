# Parameters of the feasibility node alone (e.g. on a compute machine):
#   ros2 launch rcdpr_feasibility feasibility.launch.py [params:=FILE]
/**/feasibility_node:
  ros__parameters:
    cache_dir: ""                    # "" = $RCDPR_CACHE or ~/.cache/rcdpr/maps
    data_dirs: [""]                  # directories problem files named in goals may lie in
    robot_description: tubular-outer # robot YAML or bundled case for ROS-terms problems
    workers: 0                       # map-engine threads [-] (0 = all usable cores)
    chunk_size: 0                    # configurations per chunk [-] (0 = from the memory)
    max_queued_goals: 8              # goals waiting behind the running one [-]; more: BUSY
    metrics: ""                      # all | culled | "" = core default
    action_name: rcdpr/compute_feasibility_map  # the action served (the planner's feasibility_action)
    heartbeat_period: 0.5            # heartbeat on <action_name>/heartbeat [s]
    memory_budget: 0                 # [bytes] per map (0 = $RCDPR_MEMORY_BUDGET or RAM / 2)
    compute_timeout: 0.0             # deadline of one map computation [s] (0 = none)
    time_limit: 3600.0               # longest estimated map time admitted [s] (0 = no limit)
    progress_log_period: 10.0        # least time between two progress lines in the log [s]
