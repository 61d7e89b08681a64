# A wide-area survey start over the acoustic TDMA channel: the three vehicles set out 600 m
# and more apart (the followers 850 m from each other), beyond the modem's critical range of
# 500 m, so range loss drops packets until the approach legs bring them together; the fleet
# then flies in formation to the far corner. Obstacles sit on the leader's straight line and
# between the approach legs.
name: wide-area-acoustic
bounds: {min: [0, 0, 0], max: [1000, 1000, 200]}   # metres, map_ned (z = depth, down)
safety_distance: 5.0                               # l_min, metres
obstacles:
  - {center: [300, 300, 60], radius: 40}
  - {center: [600, 600, 80], radius: 40}
  - {center: [450, 750, 100], radius: 35}
  - {center: [750, 450, 100], radius: 35}
  - {center: [830, 830, 90], radius: 30}
goal: [950, 950, 100]            # leader's goal; follower slots are goal + offset
vehicles:                        # leader first; each from a source of its own
  - {name: auv0, start: [20, 20, 20]}
  - {name: auv1, start: [620, 20, 30], offset: [10, -10, 0]}
  - {name: auv2, start: [20, 620, 30], offset: [-10, 10, 0]}
# each vehicle's mass, added mass and damping drawn within +-10 % of the model from the seed
plant_mismatch: 10
formation:
  edges: [[auv0, auv1], [auv0, auv2], [auv1, auv2]]
  range: 1000.0              # H, metres: the modem's max_range, so the range term never acts
  speed: 1.5                 # virtual leader, m/s
comms:                       # an acoustic modem: TDMA slots, propagation, range loss
  model: acoustic
  dropout: 0.0               # on top of range loss
  loss: bernoulli
  bitrate: 1200.0            # bit/s: a 24-byte packet is 0.16 s on the air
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
