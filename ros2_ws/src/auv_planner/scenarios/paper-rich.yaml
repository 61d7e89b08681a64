# Paper section 6.1, case 3: an obstacle-rich field (more than five) with the goal itself hemmed
# in: five spheres ring the goal at 17-19 m clearance and leave one way in, from the start side,
# and a sixth sits in that doorway so the way in bends; six more block and crowd the start-goal
# line.
name: paper-rich
bounds: {min: [0, 0, 0], max: [500, 500, 500]}
safety_distance: 5.0
obstacles:
  # on and around the straight line
  - {center: [100, 130, 190], radius: 25}
  - {center: [150, 165, 225], radius: 30}
  - {center: [185, 140, 250], radius: 20}
  - {center: [200, 195, 265], radius: 25}
  - {center: [140, 110, 240], radius: 20}
  - {center: [225, 200, 300], radius: 18}
  # the ring around the goal
  - {center: [300, 250, 305], radius: 28}
  - {center: [300, 250, 398], radius: 30}
  - {center: [345, 250, 350], radius: 28}
  - {center: [300, 295, 350], radius: 28}
  - {center: [300, 205, 355], radius: 26}
  # in the doorway of the ring, on the straight line 45 m short of the goal
  - {center: [268, 231, 324], radius: 15}
start: [50, 100, 150]
goal: [300, 250, 350]
