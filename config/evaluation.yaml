# Scoring gathered data (thesis §3.6.2). Metres.
thresholds_m: [0.005, 0.01, 0.02, 0.05]  # §4.1.3 / Table 4.1: an object counts as shifted when
                                          #   its estimated |dx| or |dy| exceeds the threshold
borders_m: [0.01, 0.02, 0.05]  # §4.3.3: the truth calls an object shifted only when its real
                               #   |dx| or |dy| exceeds the border (N(0, σ) shifts can be too
                               #   small to see); borders apply to disturbed worlds
density_within_m: [0.01, 0.02, 0.05]  # per object: the share of its surface this close to a
                                      #   gathered point (the issue's 1 / 2 / 5 cm)
density_max_m: 0.2       # heat map and histogram clip here: farther is "not gathered" (Fig. 4.17
                         #   shows 0–0.2 m)
heatmap_cell_m: 0.25     # top-view heat map cell: the median distance of the reference points
                         #   in each cell (Figs. 4.2 / 4.17 colour points; cells keep it readable)
crop_margin_m: 0.5       # ICP target: gathered points in the object's box grown by this, so a
                         #   shift of up to ~0.3 m (§4.1.2 moves 0.1–0.2 m in x and y) stays inside
icp_schedule_m: [0.03, 0.1, 0.5]  # max correspondence distances, run from the largest to the
                                  #   smallest: coarse finds a 0.2 m shift, fine fits tightly
icp_max_iterations: 50   # per stage; PCL's ICP converges in 10–30 on these objects
source_voxel_m: 0.01     # the object's reference points thinned to one per 1 cm voxel before ICP:
                         #   at 1 point/cm² a manipulator has ~10^5 points, and 1 cm keeps the
                         #   shape far finer than the 2 mm errors we resolve need
max_target_points: 200000  # a crop with more gathered points is thinned (seeded) for ICP speed
min_points: 50           # an object needs this many of its aligned surface points with a gathered
                         #   point within inlier_m, else it is "not evaluable" (never an error);
                         #   at the demo's 400 points/m² that is 0.125 m² of matched surface
inlier_m: 0.02           # ... "within" means this close after alignment (5 × the TLS noise)
min_observed: 0.15       # ... and at least this share of its thinned surface: a machine seen on
                         #   one narrow strip cannot fix its 6D pose. Measured on the demo
                         #   mission (40 SPs, nothing moved): at 0.05, 27 of 235 evaluable
                         #   objects slid > 5 cm (closets, pedestals under robots seen on one
                         #   face); at 0.15, 3 of 191 (cable channels, along their length)
