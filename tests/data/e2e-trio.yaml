# Three vehicles in an open field, about 45 s simulated: the lost-vehicle tests kill one of
# them at 15 s, and the survivors fly on to their slots.
name: e2e-trio
bounds: {min: [0, 0, 0], max: [150, 150, 150]}
safety_distance: 5.0
obstacles:
  - {center: [60, 20, 45], radius: 8}
goal: [45, 50, 30]
vehicles:
  - {name: auv0, start: [10, 10, 10]}
  - {name: auv1, start: [10, 25, 10], offset: [0, 15, 0]}
  - {name: auv2, start: [25, 10, 10], offset: [15, 0, 0]}
formation: {range: 400.0, speed: 1.5}
comms: {dropout: 0.0, delay: 0.2, period: 0.5}
timing: {dt: 0.1, max_time: 300.0}
