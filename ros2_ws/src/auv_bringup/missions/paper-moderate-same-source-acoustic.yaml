# The acoustic twin of paper-moderate-same-source (same fleet, same field).
# Paper section 6.2 (Figs 12a): leader and two followers, same source.
# The paper's obstacle positions are not in its text. These spheres are placed on the straight
# line of every vehicle (leader and followers, to their goal slots), so no straight path is
# feasible; their placement was checked by sampling each line (clearance < 0).
name: paper-moderate-same-source-acoustic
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
# No two vehicles alike: each one's mass, added mass and damping are drawn within +-10 %
# of the model from the run's seed; the controllers keep the nominal model.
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
