# How a mission folder stores the points it gathered (tls, lidar, gathered clouds).
# At the thesis' reference density (1 point/cm²) a 40-SP mission gathers ~2.5·10^8 TLS points:
# 5.0 GB as the plain PLY rows (20 B/point), too big for a laptop's disk and viewer.
# Figures below: README "Gathered clouds on disk" (measured, 2-core machine).
format: laz        # laz: LAS 1.4 compressed by lazrs (laspy), the point-cloud standard every
                   #   tool opens (CloudCompare, PDAL, LAStools, QGIS); coordinates kept to
                   #   0.05 mm, object_id and scan as extra dimensions (CloudCompare scalar
                   #   fields). 5.1-5.5 B per TLS point against PLY's 20: 3.6-3.9 times
                   #   smaller. ply: the plain float32 rows of earlier versions
tls_voxel_m: 0.01  # each TLS scan keeps its first point per 1 cm voxel. Why 1 cm: measured on
                   #   a 1 point/cm² hall (5 SPs, robot mode), it keeps 79 % of the points, and
                   #   the evaluation does not move: the objects' share of surface within 1 cm
                   #   of a gathered point 0.576 -> 0.575 (the density metric's first class,
                   #   §3.6.2, evaluation.density_within_m; Figs. 4.17/4.22 read "around 1 cm"
                   #   as gathered), the median distance +0.3 mm (1.0 -> 1.3 mm), every
                   #   object's ICP pose error stays below 1 mm (the reference side is thinned
                   #   to 1 cm anyway, evaluation.source_voxel_m). 2 cm would drop that share
                   #   to 0.50, 5 mm keeps 95 % of the points. At 400 points/m² (5 cm apart)
                   #   1 cm drops 1 %. 0: every point (also `ess simulate --full-points`)
