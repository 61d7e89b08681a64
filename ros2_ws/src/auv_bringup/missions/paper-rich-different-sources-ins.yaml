# The navigation twin of paper-rich-different-sources-acoustic: the same fleet, field and
# channel, but no vehicle knows where it is. Each one dead-reckons on its IMU, DVL and depth
# sensor and corrects with fixes from a USBL station at the centre of the surface, sent late by
# their travel time, and with the range each acoustic packet it hears gives to its sender
# (auv_common.navspec has every sensor default and its source).
name: paper-rich-different-sources-ins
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
goal: [490, 490, 490]            # leader's goal; follower slots are goal + offset
vehicles:                  # leader first; the paper's three sources
  - {name: auv0, start: [10, 10, 10]}
  - {name: auv1, start: [130, 260, 200], offset: [9, -9, 0]}
  - {name: auv2, start: [300, 100, 320], offset: [-9, 9, 0]}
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
