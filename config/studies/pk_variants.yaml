# Thesis §4.2.2: the PK-phase variants of Table 4.5 in the settings of Table 4.4.
# Figures: by_sensor_z.png and by_disturbance.png (Fig. 4.11), compare.png (Fig. 4.12).
# 12 variants × 3 angular combinations × 2 sensor heights × 3 disturbed versions × 3 seeds
# = 648 runs of the PK phase alone: meant for a Dask cluster (--scheduler) or a long night.
name: pk_variants
world: ../worlds/factory_hall_open.csv  # §4.2.1 model 1: the factory, 50 × 34 × 10 m at 10 cm,
                                   #   without fences and doors as in all of chapter 4;
                                   #   model 2 (the cell, 15 × 12 × 10 m at 2 cm) is
                                   #   ../worlds/factory_cell.csv: copy this file and change it
density: 400           # reference points/m² (one per 5 × 5 cm): enough for 10 cm voxels
prior: null            # the PK phase plans on the undisturbed twin; the runs scan a disturbed one
config:
  mission:
    mode: point        # §4.2: the evaluation program's point robot placed exactly at each SP,
                       #   so only the algorithm's settings affect the result

# Table 4.5: "# of SPs" low (1 per part / 8 whole) and high (5 per part / 15 whole), model
# division None or 8 parts, first SP fixed (the start) or best — best only with 8 parts, as
# the table lists it — and a 2D or 3D prior. planner.sps counts SPs per part. The runs gather
# the PK scans only (nbs.max_sps = the plan's SPs): §4.2.2 scores the PK phase alone.
variants:
  - {label: low whole fixed 2D, planner.sps: 8, planner.parts: 1, planner.first: start, planner.dims: 2, nbs.max_sps: 8}
  - {label: low whole fixed 3D, planner.sps: 8, planner.parts: 1, planner.first: start, planner.dims: 3, nbs.max_sps: 8}
  - {label: low 8 parts fixed 2D, planner.sps: 1, planner.parts: 8, planner.first: start, planner.dims: 2, nbs.max_sps: 8}
  - {label: low 8 parts fixed 3D, planner.sps: 1, planner.parts: 8, planner.first: start, planner.dims: 3, nbs.max_sps: 8}
  - {label: low 8 parts best 2D, planner.sps: 1, planner.parts: 8, planner.first: best, planner.dims: 2, nbs.max_sps: 8}
  - {label: low 8 parts best 3D, planner.sps: 1, planner.parts: 8, planner.first: best, planner.dims: 3, nbs.max_sps: 8}
  - {label: high whole fixed 2D, planner.sps: 15, planner.parts: 1, planner.first: start, planner.dims: 2, nbs.max_sps: 15}
  - {label: high whole fixed 3D, planner.sps: 15, planner.parts: 1, planner.first: start, planner.dims: 3, nbs.max_sps: 15}
  - {label: high 8 parts fixed 2D, planner.sps: 5, planner.parts: 8, planner.first: start, planner.dims: 2, nbs.max_sps: 40}
  - {label: high 8 parts fixed 3D, planner.sps: 5, planner.parts: 8, planner.first: start, planner.dims: 3, nbs.max_sps: 40}
  - {label: high 8 parts best 2D, planner.sps: 5, planner.parts: 8, planner.first: best, planner.dims: 2, nbs.max_sps: 40}
  - {label: high 8 parts best 3D, planner.sps: 5, planner.parts: 8, planner.first: best, planner.dims: 3, nbs.max_sps: 40}

axes:
  # Table 4.4's angular resolutions (hor./ver.) of the TLS and the LiDAR together. The
  # thesis' table text is garbled for Ang comb 2; read column by column it is a TLS of
  # 0.2° / 0.7° with a LiDAR of 1° / 1° (every step coarser than in Ang comb 1).
  angular:
    Ang comb 0: {tls.h_step_deg: 0.1, tls.v_step_deg: 0.1, lidar.h_step_deg: 0.2, lidar.v_step_deg: 0.7}
    Ang comb 1: {tls.h_step_deg: 0.1, tls.v_step_deg: 0.1, lidar.h_step_deg: 1.0, lidar.v_step_deg: 1.0}
    Ang comb 2: {tls.h_step_deg: 0.2, tls.v_step_deg: 0.7, lidar.h_step_deg: 1.0, lidar.v_step_deg: 1.0}
  # Table 4.4's sensor z coordinate: both scanners of the point robot at this height.
  sensor_z:
    0.8 m: {tls.height_m: 0.8, lidar.height_m: 0.8}
    1 m: {tls.height_m: 1.0, lidar.height_m: 1.0}
  # Table 4.3's model versions (ratio shifted, σ): small (1/3, 0.01 m), medium (2/3, 0.25 m),
  # big (1, 1 m); each seed disturbs its own copy.
  disturbance: [small, medium, big]

seeds: [0, 1, 2]       # §4.2.2: "every experiment was repeated three times with different seeds"
