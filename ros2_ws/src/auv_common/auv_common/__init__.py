"""The shared layer of the workspace: what every package would otherwise write again.

Pure modules (no rclpy, importable by any core): ``errors``, ``stamps``, ``frames``,
``geometry``, ``world`` (the obstacles, static or moving, at time t), ``reference``, ``loss``,
``process``. ROS modules (for nodes only): ``qos``,
``convert``, ``params``, ``node``. This file imports nothing, so a core that imports a pure
module never pulls rclpy in.
"""
