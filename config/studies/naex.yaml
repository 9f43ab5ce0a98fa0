# Thesis §4.1: the frontier-based exploration baseline (Naex) in the hall (Naex 1) and in the
# hall with 9 objects shifted by 0.1–0.2 m (Naex 2), LiDAR only, no static scans. The
# gathered cloud is the LiDAR map (2 cm points, §4.1), scored like every ESS mission.
# Compare with robot_sim.yaml (ESS, §4.3) on the same hall and the same 9 shifts (seed 0), on
# equal time (the budget below). The baseline explores 2D frontiers, then 3D ones
# (frontier.volumetric) until the budget is spent.
name: naex
world: ../worlds/factory_hall_open.csv  # chapter 4's hall without fences and doors
density: 400           # reference points/m² (one per 5 × 5 cm)
prior: null            # Naex has no prior; the twin the objects are checked against is the
                       #   undisturbed hall
config:
  mission:
    planner: frontier  # §2.6 / §4.1: Naex, frontier exploration with the LiDAR
  nbs:
    time_budget_s: 1206  # the time ESS's Exp 1 mission (robot_sim.yaml) needs for its first
                         #   6 scans, so the two are compared on equal time (robot_sim
                         #   evaluates after 6). §4.1.1's Naex ran 35 minutes (2100 s, ESS:
                         #   10 scans); that many minutes of LiDAR clouds take about 2 h of
                         #   wall time per run on 2 cores

variants:
  - {label: Naex 1 - reference model, disturbance: none}
  - {label: Naex 2 - 9 shifted objects, disturbance: thesis9}

seeds: [0]             # §4.1 ran each experiment once; seed 0 draws the same 9 shifts as
                       #   robot_sim.yaml
evaluate: true         # Tables 4.1 / 4.2, Figs. 4.2–4.9
