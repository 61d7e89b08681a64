# A short two-vehicle mission for integration tests: one sphere blocks the straight line.
name: short
bounds: {min: [0, 0, 0], max: [200, 200, 200]}
safety_distance: 5.0
obstacles:
  - {center: [50, 52, 50], radius: 12}
goal: [80, 80, 80]
vehicles:
  - {name: auv0, start: [10, 10, 10]}
  - {name: auv1, start: [10, 25, 10], offset: [0, 15, 0]}
formation:
  range: 400.0
  speed: 1.5
comms: {dropout: 0.0, delay: 0.2}
timing: {dt: 0.1, max_time: 300.0}
