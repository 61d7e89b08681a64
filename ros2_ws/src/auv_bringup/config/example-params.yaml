# ROS parameters of every node of the mission paper-moderate-same-source (three vehicles), as
# the launcher gives them: README.md's "nodes one by one" section starts the graph with it, from
# the repository root (the mission path below is relative to it; a shipped name works as well).
#
# Made from the repository root with the launcher's own functions (auv_bringup.graph), changing
# one value: the clock waits for no launcher monitor (listener_nodes: []). For another mission,
# change the path and run this again; or run `auv-mission NAME --bag bags/x` and take the
# bags/.x.logs/params.yaml it leaves (then empty the clock's listener_nodes, as here).
#
#   .venv/bin/python - <<'PY'
#   from pathlib import Path
#   from auv_bringup.graph import GraphOptions, node_parameters, write_params_file
#   from auv_planner.mission import load_mission
#   path = Path('ros2_ws/src/auv_bringup/missions/paper-moderate-same-source.yaml')
#   params = node_parameters(load_mission(path), path, GraphOptions())
#   params['/clock']['listener_nodes'] = []
#   write_params_file(params, Path('example-params.yaml'))
#   PY
/planner:
  ros__parameters:
    mission: ros2_ws/src/auv_bringup/missions/paper-moderate-same-source.yaml
    seed: 1
    algorithm: gwo
/clock:
  ros__parameters:
    vehicles:
    - auv0
    - auv1
    - auv2
    dt: 0.1
    realtime: false
    rate: 1.0
    max_time: 1500.0
    timeout: 10.0
    start_timeout: 120.0
    goals:
    - 490.0
    - 490.0
    - 490.0
    - 499.0
    - 481.0
    - 490.0
    - 481.0
    - 499.0
    - 490.0
    goal_tolerance: 2.0
    lost_at:
    - -1.0
    - -1.0
    - -1.0
    listener_nodes: []
    odometry: ground_truth/odom
/comms:
  ros__parameters:
    vehicles:
    - auv0
    - auv1
    - auv2
    edges:
    - auv0-auv1
    - auv0-auv2
    - auv1-auv2
    range: 600.0
    dt: 0.1
    model: bernoulli
    delay: 0.2
    period: 0.5
    bitrate: 1200.0
    slot: 1.0
    dropout: 0.0
    burst_length: 5.0
    loss: bernoulli
    sound_speed: 1500.0
    critical_range: 500.0
    max_range: 1000.0
    initial_positions:
    - 10.0
    - 10.0
    - 10.0
    - 19.0
    - 1.0
    - 10.0
    - 1.0
    - 19.0
    - 10.0
    lost_at:
    - -1.0
    - -1.0
    - -1.0
    seed: 1
    frame_bytes: 128
    comms_faults:
    - -1.0
/auv0/sim:
  ros__parameters:
    dt: 0.1
    seed: 1000
    initial_pose:
    - 10.0
    - 10.0
    - 10.0
    - 0.7853981633974483
    current_mean:
    - 0.1
    - -0.05
    - 0.0
    current_sigma:
    - 0.03
    - 0.03
    - 0.01
    current_time_constant: 60.0
    plant:
    - 1.0023643249400513
    - 1.0900927392651871
    - 0.9288319225439268
    thrust_fault_at: -1.0
    thrust_fault_scale: 1.0
    lost_at: -1.0
/auv0/controller:
  ros__parameters:
    dt: 0.1
    lost_at: -1.0
    reference_grace: 20.0
    start_grace: 240.0
/auv0/formation:
  ros__parameters:
    vehicles:
    - auv0
    - auv1
    - auv2
    edges:
    - auv0-auv1
    - auv0-auv2
    - auv1-auv2
    range: 600.0
    dt: 0.1
    model: bernoulli
    delay: 0.2
    period: 0.5
    bitrate: 1200.0
    slot: 1.0
    beta: 1.0
    max_lead: 2.0
    age_limit: 5.0
    safety_distance: 5.0
    lost_at: -1.0
    holds:
    - 0.0
/auv1/sim:
  ros__parameters:
    dt: 0.1
    seed: 1001
    initial_pose:
    - 19.0
    - 1.0
    - 10.0
    - 0.7853981633974483
    current_mean:
    - 0.1
    - -0.05
    - 0.0
    current_sigma:
    - 0.03
    - 0.03
    - 0.01
    current_time_constant: 60.0
    plant:
    - 0.9663744783736201
    - 1.0223791947291319
    - 1.0015265319784834
    thrust_fault_at: -1.0
    thrust_fault_scale: 1.0
    lost_at: -1.0
/auv1/controller:
  ros__parameters:
    dt: 0.1
    lost_at: -1.0
    reference_grace: 20.0
    start_grace: 240.0
/auv1/formation:
  ros__parameters:
    vehicles:
    - auv0
    - auv1
    - auv2
    edges:
    - auv0-auv1
    - auv0-auv2
    - auv1-auv2
    range: 600.0
    dt: 0.1
    model: bernoulli
    delay: 0.2
    period: 0.5
    bitrate: 1200.0
    slot: 1.0
    beta: 1.0
    max_lead: 2.0
    age_limit: 5.0
    safety_distance: 5.0
    lost_at: -1.0
    holds:
    - 0.0
/auv2/sim:
  ros__parameters:
    dt: 0.1
    seed: 1002
    initial_pose:
    - 1.0
    - 19.0
    - 10.0
    - 0.7853981633974483
    current_mean:
    - 0.1
    - -0.05
    - 0.0
    current_sigma:
    - 0.03
    - 0.03
    - 0.01
    current_time_constant: 60.0
    plant:
    - 0.9896830286664544
    - 0.9861763975088675
    - 0.9839998258784385
    thrust_fault_at: -1.0
    thrust_fault_scale: 1.0
    lost_at: -1.0
/auv2/controller:
  ros__parameters:
    dt: 0.1
    lost_at: -1.0
    reference_grace: 20.0
    start_grace: 240.0
/auv2/formation:
  ros__parameters:
    vehicles:
    - auv0
    - auv1
    - auv2
    edges:
    - auv0-auv1
    - auv0-auv2
    - auv1-auv2
    range: 600.0
    dt: 0.1
    model: bernoulli
    delay: 0.2
    period: 0.5
    bitrate: 1200.0
    slot: 1.0
    beta: 1.0
    max_lead: 2.0
    age_limit: 5.0
    safety_distance: 5.0
    lost_at: -1.0
    holds:
    - 0.0
