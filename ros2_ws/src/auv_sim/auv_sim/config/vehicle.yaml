# Vehicle model of the simulator and of the controller's equivalent control: one file, SI units.
#
# Every entry is {value, unit}; the loader (auv_sim/params.py) refuses a unit it does not expect,
# so a value can never silently change meaning. Sign convention: Fossen (2011), "Handbook of
# Marine Craft Hydrodynamics and Motion Control", hydrodynamic derivatives are the partial
# derivatives of the force, so added masses and damping coefficients are negative.
#
# Degrees of freedom: eta = [x, y, z, psi] in map_ned (z = depth, down), nu = [u, v, w, r] in
# the body frame (forward-right-down), tau = [X, Y, Z, N].

# ---- Table 2 of the paper (Panda, Das & Pati 2020, after their reference [3]) ----
mass:   {value: 2234.5, unit: kg}
length: {value: 4.215,  unit: m}
X_udot: {value: -141.9,  unit: kg}
Y_vdot: {value: -1715.4, unit: kg}
N_rdot: {value: -1349.0, unit: kg m^2/rad}
X_uu:   {value: -35.4,   unit: kg/m}
Y_vv:   {value: -667.5,  unit: kg/m}
N_rr:   {value: -310.0,  unit: kg m^2/rad^2}    # Table 2 prints no unit
N_vv:   {value: 433.8,   unit: kg}
# X_vr equals -Y_vdot to the digit: it is the added-mass Coriolis term of the surge row
# (Fossen 2011, added-mass Coriolis matrix C_A). The model uses it there, exactly once.
X_vr:   {value: 1715.4,  unit: kg/rad}
Y_ur:   {value: 103.4,   unit: kg/rad}
N_ur:   {value: -1427.0, unit: kg m/rad}
Y_uv:   {value: -346.76, unit: kg/m}
# Table 2 prints "kg"; N = N_vr v r is a moment, so dimensionally the unit is kg m/rad.
N_vr:   {value: -686.08, unit: kg m/rad}

# ---- Values Table 2 lacks: chosen here, reasons beside them ----
# Heave added mass and damping: a torpedo hull is a body of revolution, so heave sees the same
# cross-section as sway (Prestero 2001, "Verification of a six-degree of freedom simulation
# model for the REMUS AUV", MIT/WHOI thesis, sets Z_wdot = Y_vdot and Z_ww = Y_vv by that
# symmetry; so do we).
Z_wdot: {value: -1715.4, unit: kg}
Z_ww:   {value: -667.5,  unit: kg/m}
# Yaw inertia: uniform solid cylinder of the vehicle's length whose volume is the displaced
# volume of a neutrally buoyant body, V = m / rho = 2234.5 / 1025 = 2.180 m^3, so radius
# r = sqrt(V / (pi L)) = 0.406 m and I_z = m (3 r^2 + L^2) / 12 = 3400 kg m^2
# (solid-cylinder inertia about a transverse axis; REMUS's mass distribution, Prestero 2001,
# I_z / (m L^2) = 0.064, would give 2540 kg m^2: same order, the cylinder is the simpler story).
I_z:    {value: 3400.0,  unit: kg m^2}

# Restoring forces (eq. 7): W = m g, B = rho g V. The paper's vehicle is neutrally buoyant
# (assumption: centres of gravity and buoyancy aligned), so B/W = 1 and g(eta) = 0; a value
# below 1 makes the vehicle sink (heave restoring -(W - B) in the NED frame).
gravity:        {value: 9.81, unit: m/s^2}
buoyancy_ratio: {value: 1.0,  unit: '1'}

# ---- Actuators (the simulator saturates; the controller clips to the same limits) ----
# Surge: top speed u_max = sqrt(X_max / -X_uu) = sqrt(200 / 35.4) = 2.38 m/s, so a nominal
# 1.5 m/s mission (80 N of drag) keeps 120 N (0.05 m/s^2) for acceleration and disturbances.
# Sway: the centripetal force m u^2 / R of a 1.5 m/s turn of radius 15 m is about 340 N;
# 400 N also gives a pure-sway top speed of sqrt(400 / 667.5) = 0.77 m/s.
# Heave: this 4-DOF model has no pitch, so depth authority that a real torpedo AUV gets by
# pitching its hull at speed must come from the heave force. The paper's missions descend
# 480 m over 680 m of horizontal run (35 degrees): at 1.5 m/s that is 0.87 m/s of heave, which
# costs 500 N of drag. 800 N gives a top dive rate of sqrt(800 / 667.5) = 1.09 m/s, with 300 N
# left to accelerate and to hold a reference through a corner.
# Yaw: the Munk moment (Y_vdot - X_udot) u v of 1.5 m/s with a 0.2 m/s cross-current is about
# 470 N m; 1000 N m overcomes it with margin and allows r up to about 0.45 rad/s at 1.5 m/s.
max_thrust: {value: [200.0, 400.0, 800.0, 1000.0], unit: '[N, N, N, N m]'}
# Which of tau = [X, Y, Z, N] an actuator can produce. The paper's control law assumes all four
# (true here); a real torpedo AUV has no sway thruster (set the second entry to false: the
# simulator then zeroes Y, and the controller's sway demand goes unmet).
actuated:   {value: [true, true, true, true], unit: '1'}
