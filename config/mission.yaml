# What plays a simulated mission (thesis §4.1, §4.2, §4.3).
planner: ess    # ess: PK plan + Next-Best-Scan static scans (chapter 3);
                #   frontier: the §4.1 baseline (Naex-like frontier exploration, LiDAR only)
mode: robot     # robot: the kinematic Husky drives Dijkstra paths, LiDAR along the way (§4.3);
                #   point: §4.2's evaluation program — a point robot placed exactly at each SP,
                #   TLS and LiDAR scans there without noise, no driving (ess.sim.point_mission)
