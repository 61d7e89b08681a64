# A world that moves, seen by a sonar on every vehicle: the moderate paper mission's charted
# spheres, plus an uncharted one on the fleet's line, a pop-up, a drifter and a tracked
# obstacle. The planner plans around the charted static spheres only; the simulator flies the
# whole world and every vehicle's sonar pings it.
name: example-moving-world
bounds: {min: [0, 0, 0], max: [500, 500, 500]}   # metres, map_ned (z = depth, down)
safety_distance: 5.0                             # l_min, metres
obstacles:
  - {center: [130, 135, 125], radius: 40}                       # charted, static
  - {center: [370, 375, 365], radius: 40}                       # charted, static
  - {center: [250, 240, 255], radius: 25, known: false}         # uncharted: only a sonar sees it
  - {center: [300, 370, 330], radius: 15, appear_at: 300.0}     # absent before t = 300 s
  - {center: [200, 300, 200], radius: 10, velocity: [0.1, -0.1, 0.0]}   # drifts, m/s
  - {radius: 12, track: [[0.0, [400, 100, 300]], [1500.0, [100, 100, 300]]]}   # 0.2 m/s west
goal: [490, 490, 490]            # leader's goal; follower slots are goal + offset
vehicles:
  - {name: auv0, start: [10, 10, 10]}
  - {name: auv1, start: [19, 1, 10], offset: [9, -9, 0]}
  - {name: auv2, start: [1, 19, 10], offset: [-9, 9, 0]}
plant_mismatch: 10
formation:
  edges: [[auv0, auv1], [auv0, auv2], [auv1, auv2]]
  range: 600.0
  speed: 1.5
comms:
  model: bernoulli
  period: 0.5
  delay: 0.2
timing:
  dt: 0.1
  max_time: 1500.0
sonar:                     # a forward-looking imaging sonar on every vehicle
  range: 120.0             # m
  fov: [130.0, 20.0]       # degrees, horizontal and vertical
  rate: 2.0                # pings per second (every 5 steps)
  range_noise: 0.5         # m, 1 sigma
  bearing_noise: 0.5       # degrees, 1 sigma
  detection_probability: 0.9
  false_alarm_rate: 0.05   # spurious detections per ping
