# How a mission folder stores the points it gathered (tls, lidar, gathered clouds).
# At the thesis' reference density (1 point/cm²) a 40-SP mission gathers ~2.5·10^8 TLS points:
# 5.0 GB as the plain PLY rows (20 B/point), too big for a laptop's disk and viewer.
format: laz        # laz: LAS 1.4 compressed by lazrs (laspy), the point-cloud standard every
                   #   tool opens (CloudCompare, PDAL, LAStools, QGIS); coordinates kept to
                   #   0.1 mm, object_id and scan as extra dimensions (CloudCompare scalar
                   #   fields). ply: the plain float32 rows of earlier versions (no library
                   #   needed to read them, 3-4 times the bytes)
tls_voxel_m: 0.005 # each TLS scan keeps its first point per 5 mm voxel. Why 5 mm: the density
                   #   metric (§3.6.2) reads distances "around or less than 1 cm" as gathered
                   #   (Figs. 4.17, 4.22; evaluation.density_within_m starts at 1 cm), and a
                   #   dropped point's voxel keeps one within 5·√3 ≈ 9 mm of it (≈ 3 mm on
                   #   average), about the TLS's own range noise (4 mm σ); the per-object ICP
                   #   thins the reference side to 1 cm (evaluation.source_voxel_m), so a 5 mm
                   #   target loses it nothing. A coarser voxel (1 cm) would move the 1 cm
                   #   class of the density heat map. 0: every point (the full points, also
                   #   `ess simulate --full-points`)
