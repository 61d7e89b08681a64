# paper-rich-same-source in traffic: the paper's future work (dynamic obstacles). Beside the
# twelve charted spheres, two submersibles cross the fleet's path and a sphere pops up on it;
# none is on the chart, so the vehicles learn of them only through their own sonars and what
# the channel delivers, re-plan in the lockstep and steer clear with the reactive layer.
# Each was placed on the leader's track of the undisturbed flight (seed 1): the first
# submersible meets it at t = 190 s, the pop-up appears at 255.5 s 90 m ahead of it, the second
# submersible meets it at 478 s. Flown blind (replan and reactive off) the fleet hits all three.
name: paper-rich-same-source-traffic
bounds: {min: [0, 0, 0], max: [500, 500, 500]}   # metres, map_ned (z = depth, down)
safety_distance: 5.0                             # l_min, metres
obstacles:                 # twelve spheres (rich: more than five) crowding every straight line
  - {center: [100, 100, 95], radius: 30}
  - {center: [170, 175, 165], radius: 32}
  - {center: [250, 245, 255], radius: 35}
  - {center: [330, 335, 325], radius: 32}
  - {center: [410, 410, 405], radius: 30}
  - {center: [210, 300, 250], radius: 30}
  - {center: [310, 380, 340], radius: 30}
  - {center: [400, 290, 405], radius: 28}
  - {center: [250, 170, 300], radius: 28}
  - {center: [430, 460, 450], radius: 20}
  - {center: [180, 60, 180], radius: 25}
  - {center: [360, 214, 371], radius: 25}
  # not on the chart: submersibles on two-point tracks [[t, [x, y, z]], ...] (m, s), a pop-up
  - {track: [[80.0, [182.4, 12.9, 155.5]], [300.0, [24.1, 165.6, 155.5]]], radius: 4.0, known: false}
  - {center: [194.5, 183.9, 265.7], radius: 7.0, known: false, appear_at: 255.5}
  - {track: [[386.7, [264.0, 390.8, 383.0]], [570.1, [407.8, 224.3, 383.0]]], radius: 4.0, known: false}
goal: [490, 490, 490]            # leader's goal; follower slots are goal + offset
vehicles:                  # leader first; followers start in their slots around the source
  - {name: auv0, start: [10, 10, 10]}
  - {name: auv1, start: [19, 1, 10], offset: [9, -9, 0]}
  - {name: auv2, start: [1, 19, 10], offset: [-9, 9, 0]}
# No two vehicles alike: each one's mass, added mass and damping are drawn within +-10 %
# of the model from the run's seed; the controllers keep the nominal model.
plant_mismatch: 10
formation:
  edges: [[auv0, auv1], [auv0, auv2], [auv1, auv2]]
  range: 600.0               # H, metres: the whole cube, so links are never range-limited here
  speed: 1.5                 # virtual leader, m/s
comms:                       # the paper's mild communication: a packet every half second
  model: bernoulli
  dropout: 0.0
  period: 0.5                # seconds between two packets of a vehicle
  delay: 0.2                 # seconds
timing:
  dt: 0.1                    # seconds
  max_time: 1500.0           # simulated seconds
current:                     # map_ned, m/s: a steady set plus a Gauss-Markov wander per vehicle
  mean: [0.1, -0.05, 0.0]
  sigma: [0.03, 0.03, 0.01]
  time_constant: 60.0        # seconds
sonar:                       # a 3-D forward-looking sonar on each hull: the fleet dives at
  range: 120.0               # about 35 degrees, below a 20-degree imaging sonar's fan
  fov: [130.0, 90.0]         # deg, horizontal and vertical
  rate: 2.0                  # pings per second
replan: {enabled: true, budget: 2.0}   # the defaults with a sonar, said here
reactive: {enabled: true}
