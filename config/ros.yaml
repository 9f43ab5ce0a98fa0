# The ROS 2 interface of `ess robot` (and of `ess sim-robot`, which plays the robot's side of
# every topic below). Defaults: a Clearpath Husky with Nav2, an Ouster OS0 (ouster_ros
# driver), the joy driver with an Xbox 360 pad, and a twist_mux in front of the base.
map_frame: map                  # frame of the pose, the goals and every published model
lidar_topic: /ouster/points     # sensor_msgs/PointCloud2 in the sensor's frame
lidar_reliability: best_effort  # best_effort receives from any publisher (the Ouster driver
                                #   publishes best effort); reliable only from reliable ones
lidar_depth: 2                  # clouds queued by DDS: newer ones replace what is not taken
lidar_offset_x_m: 0.0           # the LiDAR in the base frame (what TF's static base→sensor
lidar_offset_y_m: 0.0           #   transform would say; there is no TF without tf2_ros)
lidar_offset_z_m: null          # null: lidar.height_m, the base frame lying on the floor
lidar_offset_yaw_deg: 0.0       # sensor x axis against the base's, counter-clockwise
lidar_min_range_m: 0.3          # closer points are dropped: the driver's zeros for no
                                #   return, and the robot's own frame
cloud_min_travel_m: 1.0         # a cloud is used when the sensor moved this far since the
cloud_min_turn_deg: 30.0        #   last one used, or turned this much (0 and 0: every cloud)
pose_topic: /amcl_pose          # the localisation's pose of the base in map_frame
pose_type: pose_with_covariance # pose_with_covariance (AMCL, slam_toolbox) or odometry
pose_gap_s: 1.0                 # a cloud between two poses further apart than this has no
                                #   trustworthy pose: dropped (use a pose topic of >= 2 Hz;
                                #   AMCL's amcl_pose only comes when the robot moved)
pending_clouds: 20              # clouds waiting for their pose; more: the oldest is dropped
joy_topic: /joy                 # sensor_msgs/Joy of the game pad
cmd_vel_topic: /cmd_vel_teleop  # geometry_msgs/Twist of teleop and stop: a twist_mux input
                                #   with priority over Nav2's
navigate_action: /navigate_to_pose  # nav2_msgs/action/NavigateToPose (bt_navigator)
clear_costmap_service: /local_costmap/clear_entirely_local_costmap  # Start button
goal_response_timeout_s: 5.0    # a goal neither accepted nor rejected by then counts rejected
scan_done_service: /ess/scan_done  # std_srvs/Trigger: the scan is finished (like button A)
scan_time_s: null               # a number: the scan counts as finished after this long
                                #   (unattended runs); null: wait for A or the service
state_topic: /ess/state         # std_msgs/String, transient local: the controller's state
events_topic: /ess/events       # std_msgs/String: every journal line, as JSON
markers_topic: /ess/scan_positions  # visualization_msgs/MarkerArray: planned, visited SPs
path_topic: /ess/pk_path        # nav_msgs/Path: the PK phase's SP order
grid_topic: /ess/grid           # nav_msgs/OccupancyGrid: the 2D projection of the prior
dynamic_model_topic: /ess/dynamic_model  # sensor_msgs/PointCloud2: occupied voxel centres
static_model_topic: /ess/static_model    #   of the dynamic and the static model ...
model_period_s: 5.0             # ... at most this often (a model is large)
service_prefix: /ess            # std_srvs/Trigger services PREFIX/pause, /resume, /go_home
step_rate_hz: 20.0              # controller ticks per second (wall clock)
clock_rate_hz: 50.0             # ess sim-robot: /clock messages per wall second
