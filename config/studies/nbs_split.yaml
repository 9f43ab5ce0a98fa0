# Thesis §4.2.3: how many of the 30 SPs to plan ahead in the PK phase — none, 8 or 15 — for
# two angular-resolution combinations. Figure: curves.png (Fig. 4.13).
name: nbs_split
world: ../worlds/factory_hall_open.csv  # §4.2.1 factory model, fences removed as in chapter 4
density: 400           # reference points/m² (one per 5 × 5 cm): enough for 10 cm voxels
prior: null            # the PK phase plans on the undisturbed twin
config:
  mission:
    mode: point        # §4.2: the evaluation program's point robot (placed exactly at each SP)
  nbs:
    max_sps: 30        # §4.2.3: "30 scans were gathered"
    gain_threshold: 1  # ... by every variant: the default 300 ends the NBS phase early (the
                       #   8/22 plan stopped after 23 scans)
  tls:
    height_m: 1.0      # §4.2.3: "the sensor z coordinate was set to 1 m" (it made no
  lidar:               #   difference in §4.2.2), for both scanners of the point robot
    height_m: 1.0

# Fig. 4.13's three strategies: no prior (30 online), 8/22 and 15/15 (offline/online).
variants:
  - {label: No prior - 30 online, pk: false}
  - {label: 8/22 (offline/online), planner.sps: 8}
  - {label: 15/15 (offline/online), planner.sps: 15}

axes:
  # Table 4.4's Ang comb 0 and 1 (hor./ver.), the two of Fig. 4.13.
  angular:
    Ang comb 0: {tls.h_step_deg: 0.1, tls.v_step_deg: 0.1, lidar.h_step_deg: 0.2, lidar.v_step_deg: 0.7}
    Ang comb 1: {tls.h_step_deg: 0.1, tls.v_step_deg: 0.1, lidar.h_step_deg: 1.0, lidar.v_step_deg: 1.0}
  disturbance: [medium]  # §4.2.3: "the chosen model version was the middle disturbed one"

seeds: [0, 1, 2]       # as in §4.2.2: three seeds of the pseudo-random SPC generation
