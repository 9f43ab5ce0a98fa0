# Game-pad teleop (thesis §3.5.2, Fig. 3.9): indices into sensor_msgs/Joy's buttons and axes.
# Defaults: an Xbox 360 pad under the ROS joy driver (joy_node / game_controller_node).
button_a: 0            # scan finished
button_b: 1            # resume the paused experiment
button_x: 2            # go to the start and pause
button_y: 3            # stop; the current position is the target SP
button_lb: 4           # held + left stick: drive
button_rb: 5           # held + left stick: drive
button_start: 7        # clear the navigation's local map
axis_lt: 2             # stop; teleop while held
axis_rt: 5             # safety: A, B, X, Y and Start count only while it is held
axis_linear: 1         # left stick up/down: forward speed (+1 = up)
axis_angular: 0        # left stick left/right: turn rate (+1 = left, counter-clockwise)
trigger_held_below: -0.5  # the joy driver reports a trigger as 1.0 released .. -1.0 pressed,
                          #   and 0.0 until first touched: that 0.0 must not count as held
stick_deadzone: 0.1    # stick values this close to 0 are 0
max_linear_m_s: 0.5    # teleop speed limits: half the Husky's 1 m/s, the operator walks along
max_angular_deg_s: 45.0 # and 45°/s: slow enough to follow on foot
