# Thesis §4.3: whole missions of the robot (Table 4.6) with 15 and 25 PK SPs out of 40, in the
# hall with 9 shifted objects (§4.1.2, §4.3.2) and in the small disturbance of §4.2 (§4.3.3).
# curves.png shows S_M after 25, 30, 35 and 40 SPs, the points §4.3 evaluates.
name: robot_sim
world: ../worlds/factory_hall_open.csv  # the hall of §4.1–§4.3: chapter 4 removed fences and doors
density: 400           # reference points/m² (one per 5 × 5 cm)
prior: null            # the PK phase plans on the undisturbed twin (the "reference model")
config:
  mission:
    mode: robot        # §4.3: the Husky drives, the LiDAR scans along the way
  nbs:
    max_sps: 40        # §4.3: evaluated after 25, 30, 35 and 40 SPs (curves.csv has each)
    gain_threshold: 1  # §4.3 gathered all 40 SPs; the default 300 ends the NBS phase after
                       #   19–23 SPs in the fence-free hall (measured), so only a scan that
                       #   adds nothing new ends it here
  planner:             # Table 4.6:
    parts: 1           #   model division: None
    first: start       #   first SP: fixed (the starting position)
    dims: 3            #   3D prior
  tls: BLK360-0.05     #   TLS 0.05° / 0.05°
  lidar: Ouster-OS0    #   LiDAR 0.2° / 0.7° (Ang comb 0); the TLS preset is at Table
                       #   4.6's 1 m (config/scanners.yaml gives both heights' reasons)

# Table 4.6's "# of SPs: high (15 and 25)" planned in the PK phase.
variants:
  - {label: Exp 1 - 15 PK, planner.sps: 15}
  - {label: Exp 2 - 25 PK, planner.sps: 25}

axes:
  # thesis9: §4.1.2's nine objects (3 manipulators, 4 lifters, 2 others) shifted by ±0.1–0.2 m
  # (§4.3.2); small: Table 4.3's small version (§4.3.3).
  disturbance: [thesis9, small]

seeds: [0]             # §4.3 ran each experiment once

# Table 4.7 / Figs. 4.17–4.25: the gathered TLS data scored against the truth, the objects
# checked against the undisturbed twin, after 25, 30, 35 and 40 SPs, and after 6 and 10: the
# scans done within the first 20 and 35 minutes (naex.yaml's budget, §4.1's Naex 1 length).
evaluate: {after: [6, 10, 25, 30, 35]}
