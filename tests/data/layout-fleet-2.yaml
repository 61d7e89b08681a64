# Two vehicles, one sphere beside the line: the fleet the two-vehicle Foxglove layout is
# checked against (tests/test_foxglove_layout.py flies its first seconds).
name: layout-fleet-2
bounds: {min: [0, 0, 0], max: [100, 100, 100]}
safety_distance: 5.0
obstacles:
  - {center: [30, 20, 22], radius: 6}
goal: [45, 40, 30]
vehicles:
  - {name: auv0, start: [10, 10, 10]}
  - {name: auv1, start: [10, 25, 10], offset: [0, 15, 0]}
formation: {range: 200.0, speed: 1.5}
comms: {dropout: 0.3, delay: 0.2, model: gilbert-elliott, burst_length: 3.0}
timing: {dt: 0.1, max_time: 200.0}
