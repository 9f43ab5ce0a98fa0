# The high-level controller (thesis §3.5.1, Fig. 3.8). Metres, seconds.
reach_timeout_s: 60.0         # a goal not reached within this + per_m × its straight-line
reach_timeout_per_m_s: 3.0    #   distance is given up (the thesis' "reaching timeout"); at
                              #   1 m/s a path is rarely 2× the straight line: 3 s/m + 1 min
on_reach_timeout: scan        # scan: where it stands (Fig. 3.8); skip: drop the SP, plan on
stop_timeout_s: 5.0           # STUCK: the stop counts as done after this long without word
checkpoint_spacing_m: 1.0     # a trajectory position is saved every metre driven ...
checkpoints_kept: 20          # ... the last 20 of them (§3.5.1 "the last several")
checkpoint_min_distance_m: 1.5  # a checkpoint this close to where it got stuck is no escape
start_tolerance_m: 0.3        # an SP this close to the robot is where it stands: scan here
# The navigation's feedback (Nav2 NavigateToPose: distance remaining, recoveries) as a
# second stuck detector, for a stack that keeps trying without ever reporting failure.
progress_timeout_s: 30.0      # distance remaining not down by progress_min_m for this long
progress_min_m: 0.5           #   = stuck (Nav2's own progress checker gives up after 10 s)
max_recoveries: 4             # more recoveries than this = stuck: backtracking to a known
                              #   free checkpoint beats Nav2's 6 retries in a cluttered hall
# A scan that never finishes: neither the scanner nor the operator (A) says it is done (the
# TLS hung, the operator walked away). 900 s is 5× the BLK360's medium scan (180 s) and 3× its
# high mode (290 s): no real scan takes that long, and a mission loses at most 15 minutes.
scan_timeout_s: 900.0         # null: wait for ever (the pre-fault behaviour)
on_scan_timeout: continue     # continue: a `scan_timeout` line, then on to the next SP as if
                              #   the scan had finished (its data may be missing); end: the
                              #   experiment ends there (END_OF_EXPERIMENT, home)
# Where a scan is registered: the pose of the newest LiDAR cloud (what the models were built
# from), unless that cloud is older than this; then the localisation's pose. At 10 Hz a cloud
# older than 0.5 s at a stop means clouds were lost (a drop-out) or left out while standing
# (the ROS intake uses one per metre): the last one may be up to a metre back on the way.
scan_pose_max_age_s: 0.5     # s (the rule above)
