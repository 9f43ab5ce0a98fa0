# Planning in a real building scanned as an OctoMap (e.g. geb079.bt, an office corridor):
# corridors of about 1.5 m leave no room for the Husky's turning circle (0.66 m inflation),
# so inflate by its half width plus a little and sample candidates more densely.
robot:
  inflation_radius_m: 0.3   # half the 0.7 m width, less the map's own wall thickness
planner:
  candidate_step_m: 1.0     # corridor-scale lattice: a 2 m step would miss side rooms
  candidate_offset_m: 0.5
  sps: 10
tls: BLK360-0.05
