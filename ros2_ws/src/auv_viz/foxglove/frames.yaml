# Static frames of the AUV graph, for auv-record --static-tf and auv-foxglove --static-tf.
#
# The graph's world frame is map_ned (x north, y east, z depth, positive down; Fossen's NED).
# Viewers (Foxglove's 3D panel, RViz) expect a z-up world: map, ENU as REP 105 defines it
# (x east, y north, z up). The transform map -> map_ned is the pose of map_ned in map: the half
# turn about (x + y)/sqrt(2), so x_ned = y_enu, y_ned = x_enu, z_ned = -z_enu; quaternion
# (x, y, z, w) = (sqrt(2)/2, sqrt(2)/2, 0, 0), equal to rpy (pi, 0, pi/2) (auv_bag.tf tests both
# against the rotation matrix). With it, a 3D panel whose fixed frame is map draws depth
# downward. Vehicle body frames (<ns>/base_link_frd) hang under map_ned through /tf from
# odometry (--tf-from-odometry).
- parent: map
  child: map_ned
  translation: [0.0, 0.0, 0.0]
  rotation: [0.7071067811865476, 0.7071067811865476, 0.0, 0.0]
