# paper-moderate-same-source with a sphere the chart does not have: a wreck of 8 m radius
# lies on the leader's planned path (placed on its undisturbed track of seed 1, met at
# t = 298 s). The vehicles find it with their sonars, re-plan around it in the lockstep and
# the followers fly the leader's detour on their translates. Flown blind (replan and reactive
# off) the leader hits it.
name: paper-moderate-same-source-uncharted
bounds: {min: [0, 0, 0], max: [500, 500, 500]}   # metres, map_ned (z = depth, down)
safety_distance: 5.0                             # l_min, metres
obstacles:                 # five spheres (moderate: N_o <= 5) on every vehicle's straight line
  - {center: [130, 135, 125], radius: 40}
  - {center: [250, 240, 255], radius: 45}
  - {center: [370, 375, 365], radius: 40}
  - {center: [300, 370, 330], radius: 30}
  - {center: [400, 290, 405], radius: 30}
  - {center: [157.8, 172.0, 242.2], radius: 8.0, known: false}   # not on the chart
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
