"""AUV dynamics (eqs. 3-13, Table 2), RK4, ocean current; simulator and clock nodes."""
