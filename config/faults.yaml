# Faults the simulator injects (ess.sim.faults), all off by default: with every probability 0
# and every list empty a mission is exactly the mission without faults. Each one writes a
# `fault` line (kind, t, what) into the journal when it happens. Probabilities are drawn from
# the mission's seed: the same seed, the same faults. Times are on the mission clock (s);
# goals and scans are counted from 1 in the order the controller sends/starts them.
nav_abort:              # the navigation aborts a goal on the way (Nav2: controller/planner fail)
  probability: 0.0      #   per goal, at a random point of its drive
  goals: []             #   and these goals
stuck:                  # the robot stops (a cable, a pallet edge) while the stack keeps trying
  probability: 0.0      #   per goal, at a random point of its drive
  goals: []             #   and these goals
  for_s: 60.0           #   how long it cannot move (a minute: someone has to come and help)
  reported: true        #   true: the stack gives up after robot.stuck_timeout_s (Nav2's
                        #   progress checker); false: it never says so, only the controller's
                        #   progress check (control.progress_timeout_s) sees it
blocked_goal:           # an object the twin does not have (a pallet, a parked forklift) stands
  probability: 0.0      #   on the goal from when it is sent: LiDAR and navigation see it
  goals: []             #   and these goals
  radius_m: 0.6         #   a Euro pallet's half diagonal (1.2 × 0.8 m) ...
  height_m: 1.2         #   ... loaded to 1.2 m
scan_hang:              # the TLS never reports the end of a scan, and no A comes
  probability: 0.0      #   per scan
  scans: []             #   and these scans
lidar_dropout:          # LiDAR clouds that never arrive (driver restart, network)
  probability: 0.0      #   per cloud
  at_s: []              #   and no cloud from each of these times ...
  for_s: 10.0           #   ... for this long (an Ouster driver restart takes ~10 s)
bad_points:             # NaN/Inf points in a cloud (no-return pixels, a corrupted packet)
  probability: 0.0      #   per cloud
  fraction: 0.1         #   this share of its points more, not finite
localisation:           # the believed pose drifts and jumps; the maps are built from it
  drift_xy_m_per_min: 0.0     # drift in x-y, direction drawn once per mission ...
  drift_z_m_per_min: 0.0      # ... in z (signed): the real robot of §4 saw 0.4 m in z
  drift_yaw_deg_per_min: 0.0  # ... in yaw (signed)
  max_drift_xy_m: 1.0         # the drift grows to these and stays there (a localisation
  max_drift_z_m: 0.4          #   that keeps a bounded error; 0.4 m: the thesis' real z error)
  max_drift_yaw_deg: 5.0      #   degrees
  jump_at_s: []               # sudden jumps (relocalisation in the wrong place) at these times
  jump_xy_m: 0.5              #   each this far in x-y (direction drawn per jump) ...
  jump_z_m: 0.0               #   ... in z (signed) ...
  jump_yaw_deg: 0.0           #   ... and in yaw (signed); a jump stays (nothing corrects it)
teleop:                 # the operator takes the pad unasked (LT held, or a bumper + stick)
  per_hour: 0.0         #   interventions per hour of mission time (a Poisson process)
  at_s: []              #   and at these times
  for_s: 15.0           #   each this long
  drive_share: 0.5      #   the share that drives (bumper + a random stick), the rest hold LT
