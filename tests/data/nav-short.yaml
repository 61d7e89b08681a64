# A short navigation flight for the end-to-end tests: two vehicles in a small field, no vehicle
# knows where it is. Each one dead-reckons on its IMU, DVL (bottom lock: the seabed is 70 m
# below) and depth sensor, and corrects with USBL fixes every 2 s (delivered 3 steps late:
# ceil(400 m / 1500 m/s / 0.1 s), the longest travel time) and with the ranges of the frames
# it hears over the acoustic channel. The formation error counts from 20 s (formed at 0 s,
# plus the settling time).
name: nav
bounds: {min: [0, 0, 0], max: [120, 120, 100]}
safety_distance: 5.0
obstacles:
  - {center: [60, 40, 30], radius: 6}
goal: [100, 100, 30]
vehicles:
  - {name: auv0, start: [10, 10, 30]}
  - {name: auv1, start: [10, 25, 30], offset: [0, 15, 0]}
plant_mismatch: 10
formation: {range: 400.0, speed: 1.5}
comms: {model: acoustic}
timing: {dt: 0.1, max_time: 300.0}
current: {mean: [0.1, -0.05, 0.0], sigma: [0.03, 0.03, 0.01], time_constant: 60.0}
navigation:
  model: ins-dvl
  fixes: [usbl, ranging]
  usbl: {period: 2.0, noise: 0.005, max_range: 400.0}
