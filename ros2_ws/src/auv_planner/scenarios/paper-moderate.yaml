# Paper section 6.1, case 2: a moderate field (N_o <= 5). The paper's obstacle positions are not
# in its text; these four spheres sit on and beside the start-goal line so the straight path is
# blocked three times and the best path must weave between them.
name: paper-moderate
bounds: {min: [0, 0, 0], max: [500, 500, 500]}
safety_distance: 5.0
obstacles:
  - {center: [120, 150, 200], radius: 35}
  - {center: [180, 170, 260], radius: 30}
  - {center: [250, 222, 308], radius: 25}
  - {center: [215, 150, 230], radius: 22}
start: [50, 100, 150]
goal: [300, 250, 350]
