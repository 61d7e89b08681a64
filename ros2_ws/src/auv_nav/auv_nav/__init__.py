"""Navigation filter (extended Kalman filter on IMU, DVL, depth, USBL and ranges) and its node."""
