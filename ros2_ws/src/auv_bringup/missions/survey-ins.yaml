# A survey near the seabed, out of the USBL station's reach for a stretch. The fleet sets out
# near the station, in formation, and crosses the field to its far corner 50 m above a flat
# seabed (the DVL keeps bottom lock). The station, over the start, measures to 800 m of slant
# range: beyond it the vehicles dead-reckon on their IMU, DVL and depth sensor alone, and their
# navigation error grows with the distance flown until the run ends.
name: survey-ins
bounds: {min: [0, 0, 0], max: [1000, 1000, 200]}   # metres, map_ned (z = depth, down)
safety_distance: 5.0                               # l_min, metres
obstacles:                       # boulders on the seabed, in the way of the survey
  - {center: [300, 300, 150], radius: 40}
  - {center: [600, 600, 150], radius: 40}
  - {center: [450, 760, 150], radius: 35}
  - {center: [760, 450, 150], radius: 35}
goal: [950, 950, 120]            # leader's goal; follower slots are goal + offset
vehicles:                        # leader first; the followers start in their slots
  - {name: auv0, start: [40, 40, 120]}
  - {name: auv1, start: [50, 30, 120], offset: [10, -10, 0]}
  - {name: auv2, start: [30, 50, 120], offset: [-10, 10, 0]}
plant_mismatch: 10               # each plant within +-10 % of the model, drawn from the seed
formation:
  edges: [[auv0, auv1], [auv0, auv2], [auv1, auv2]]
  range: 1000.0              # H, metres
  speed: 1.5                 # virtual leader, m/s
comms:                       # an acoustic modem: TDMA slots, propagation, range loss
  model: acoustic
  dropout: 0.0               # on top of range loss
  loss: bernoulli
  bitrate: 1200.0            # bit/s
  slot: 1.0                  # s per vehicle: cycle 3 s for three vehicles
  sound_speed: 1500.0        # m/s
  critical_range: 500.0      # m: no range loss within
  max_range: 1000.0          # m: nothing arrives beyond
timing:
  dt: 0.1                    # seconds
  max_time: 1800.0           # simulated seconds
current:                     # map_ned, m/s: a steady set plus a Gauss-Markov wander per vehicle
  mean: [0.1, -0.05, 0.0]
  sigma: [0.03, 0.03, 0.01]
  time_constant: 60.0        # seconds
navigation:
  model: ins-dvl
  fixes: [usbl]
  usbl: {position: [50, 50, 0], period: 10.0, noise: 0.005, max_range: 800.0}
  seabed: 170.0              # m: 50 m below the fleet, well within the DVL's bottom lock
