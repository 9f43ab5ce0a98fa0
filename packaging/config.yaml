# ESS settings for the robot, read by ess-robot-launch (ESS_CONFIG in /etc/ess/robot.env).
# Only what differs from the defaults goes here; the defaults, every value explained, are in
# /opt/venvs/ess/lib/python3*/site-packages/ess/config/*.yaml (one file a section). A wrong
# key or value stops `ess robot` with the file, the field and what was expected.
#
# ros:
#   lidar_topic: /ouster/points
#   pose_topic: /amcl_pose
#   joy_topic: /joy
# planner:
#   sps: 15
# nbs:
#   max_sps: 40
