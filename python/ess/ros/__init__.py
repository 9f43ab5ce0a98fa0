"""The ROS 2 bridge (thesis §3.5): the only package of ESS that imports rclpy.

- `pointcloud2` and `bag`: message conversion and rosbag2 files, pure (no rclpy), so
  `ess replay` runs without ROS;
- `intake`: which LiDAR clouds the mission uses, and where they were taken from;
- `node`: `ess robot`, the controller's interfaces over Nav2, the LiDAR, localisation and
  the game pad;
- `sim_node`: `ess sim-robot`, the simulator behind the same topics and actions.

Importing this package imports no rclpy; the modules that need it import it themselves.
"""
