# Paper section 6.1, case 1: no obstacles. The optimum is the straight line, 353.553 m.
name: paper-free
bounds: {min: [0, 0, 0], max: [500, 500, 500]}   # metres, map_ned (z = depth, down)
safety_distance: 5.0                             # l_min of eq. 35, metres
obstacles: []
start: [50, 100, 150]
goal: [300, 250, 350]
