# The navigation twin of paper-moderate-same-source-acoustic: the same fleet, field and channel,
# but no vehicle knows where it is. Each one dead-reckons on its IMU, DVL and depth sensor and
# corrects with fixes from a USBL station at the centre of the surface, sent late by their
# travel time, and with the range each acoustic packet it hears gives to its sender
# (auv_common.navspec has every sensor default and its source).
name: paper-moderate-same-source-ins
bounds: {min: [0, 0, 0], max: [500, 500, 500]}   # metres, map_ned (z = depth, down)
safety_distance: 5.0                             # l_min, metres
obstacles:                 # five spheres (moderate: N_o <= 5) on every vehicle's straight line
  - {center: [130, 135, 125], radius: 40}
  - {center: [250, 240, 255], radius: 45}
  - {center: [370, 375, 365], radius: 40}
  - {center: [300, 370, 330], radius: 30}
  - {center: [400, 290, 405], radius: 30}
goal: [490, 490, 490]            # leader's goal; follower slots are goal + offset
vehicles:                  # leader first; followers start in their slots around the source
  - {name: auv0, start: [10, 10, 10]}
  - {name: auv1, start: [19, 1, 10], offset: [9, -9, 0]}
  - {name: auv2, start: [1, 19, 10], offset: [-9, 9, 0]}
plant_mismatch: 10
formation:
  edges: [[auv0, auv1], [auv0, auv2], [auv1, auv2]]
  range: 600.0               # H, metres: the whole cube, so links are never range-limited here
  speed: 1.5                 # virtual leader, m/s
comms:                       # an acoustic modem: TDMA slots, propagation, range loss
  model: acoustic
  dropout: 0.0               # on top of range loss
  loss: bernoulli            # independent; gilbert-elliott for bursts
  bitrate: 1200.0            # bit/s: a 24-byte packet is 0.16 s on the air
  slot: 1.0                  # s per vehicle: cycle 3 s for three vehicles
  sound_speed: 1500.0        # m/s
  critical_range: 500.0      # m: no range loss within
  max_range: 1000.0          # m: nothing arrives beyond
timing:
  dt: 0.1                    # seconds
  max_time: 1500.0           # simulated seconds
current:                     # map_ned, m/s: a steady set plus a Gauss-Markov wander per vehicle
  mean: [0.1, -0.05, 0.0]
  sigma: [0.03, 0.03, 0.01]
  time_constant: 60.0        # seconds
navigation:                  # what each vehicle's odometry is: a filter on its own sensors
  model: ins-dvl             # truth (the paper's assumption) | ins-dvl
  fixes: [usbl, ranging]     # USBL fixes from the station, and a range in every packet heard
  usbl: {position: [250, 250, 0], period: 10.0, noise: 0.005, max_range: 1000.0}
