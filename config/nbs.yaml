# The Next-Best-Scan phase (thesis §3.4). Metres, degrees, seconds.
neighbourhood_m: 12.0     # §3.4.4: "should be tuned for the environment"; 12 m spans an
                          #   aisle and the cells on both sides of it in the sample hall
candidates: 50            # §3.4.4 keeps the SPC count steady; 50 is the decision benchmark's
min_candidates: 15        # fewer free known candidates: grow the neighbourhood (§3.4.4)
growth: 1.5               # each growth multiplies the side by this
max_growths: 4            # 12 m × 1.5^4 ≈ 61 m: the whole sample hall
noise_sigma_m: 1.0        # §3.4.4: each sample disturbed by N(0, 1) (read as metres)
min_distance_m: 1.5       # §3.4.4: a new SP must be farther than this from the current one
max_redraws: 5            # §3.4.4: "up to five times"
gain_step_deg: 0.95       # Eq. 3.6: atan(0.1 m / 6 m) ≈ 0.95°
gain_band: [0.1, 5.0]     # §3.4.5: unknown voxels count between 0.1 m (not the floor) and
                          #   5 m (not the roof) above the floor: the equipment's heights
gain_threshold: 300       # §3.4.6: below this many new voxels (3 m² of surface at 0.1 m)
                          #   a scan is not worth its minutes: return to the start
after_return: stop        # §3.4.6: at the start, stop (or 'continue' from there)
max_sps: 40               # §4.3: 40 SPs per mission (15 PK + 25 NBS)
time_budget_s: 14400      # 4 h: one night shift's share of a hall of this size
operator_filter: true     # §3.4.3: drop points of the operator walking behind the robot
operator_sector_deg: 60   # §3.4.3: a 60° sector behind the robot ...
operator_distance_m: 2.0  # ... closer than 2 m
eraser_every: 10          # §3.4.3: the dynamic-object eraser on every 10th cloud
lidar_spacing_m: 0.5      # a LiDAR cloud every 0.5 m of driving (and at every stop)
