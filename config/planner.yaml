# The PK phase (thesis §3.3, §3.4.7). Metres, degrees.
z_band: [0.1, 0.9]       # §3.3.1: project z ∈ [0.1, 0.9] m above the floor to 2D — the robot
                         #   runs over lower things; 0.9 m is about the robot's height
target_band: [0.1, 7.0]  # 3D coverage counts occupied voxels this high above the floor (the
                         #   height interval of §3.4.5): 0.1 m drops the floor layer, 7 m is
                         #   above the sample hall's tallest equipment (lifters 6.5 m, robots on
                         #   pedestals 3.7 m) and below its 10 m roof, so machines decide
floor_z: null            # null: detect the floor (lowest dominant occupied layer); a number
                         #   is the floor's world z (`--floor-z`)
candidate_step_m: 2.0    # §3.3.1 subsampling step (the thesis gives none): on the sample hall
                         #   (0.1 m, inflated) 425 lattice points → 360 free reachable SPCs,
                         #   ≥ 200 as issue 3's benchmark wants; 1.5 m gives 594 (slower)
candidate_offset_m: 1.0  # random offset uniform in ±this: half the step, so re-draws can
                         #   reach any point of the sample's square (the thesis gives none)
max_redraws: 5           # §3.3.1: "five times at maximum"
dims: 3                  # 3D prior: higher similarity scores than 2D in §4.2 (Fig. 4.12)
visibility: auto         # auto: '2d' when dims is 2, 'tls' (reverse, §3.3.3) when 3 — the TLS
                         #   special case that sees every model voxel; 'forward' for rays
circle: angle            # §3.3.2: angle increment is preferred (Bresenham too slow at 60 m)
angle_step_2d_deg: 0.1   # 2D rays: Tab. 4.4's 0.1° TLS setting; at 60 m / 0.1 m cells an arc
                         #   step of atan(0.1/60) = 0.095° reaches every cell on the circle
angle_step_3d_deg: 1.0   # forward 3D rays: Eq. 3.6, atan(0.1 m / 6 m) ≈ 1° covers 0.1 m
                         #   voxels at the hall's mean scan distance; Tab. 4.4's 1° setting
traversal: dense         # the core's DenseGrid walk (≈10× castRay); 'castray' = OctoMap's
sps: 15                  # §4.3: 15 PK SPs (Tab. 4.6 "high"); `make demo` plans 15
min_gain: 1              # §3.3.4: stop when an SP adds fewer new cells/voxels than this
                         #   (1: stop only when nothing new is seen; sps is the usual limit)
first: start             # §4.2.2: the start as first SP costs no coverage, and its known pose
                         #   helps localisation (Tab. 4.6 "fixed")
parts: 1                 # §3.4.7 model division; 1 = undivided (Tab. 4.6 "None")
part_mode: merged        # §3.4.7 way 1: NBS ignores the parts; 'sequential' = way 2: the
                         #   parts one after another, NBS restricted to the current part
order: improved          # §3.3.5 SP order driven: the thesis' greedy nearest neighbour, then
                         #   2-opt / Or-opt (exact up to 10 SPs), never longer; 'greedy' drives
                         #   the thesis' own order to replay its runs (both lengths reported)
seed: 0                  # one seeded numpy Generator for the SPC offsets (same seed, same plan)
