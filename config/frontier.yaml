# The frontier-exploration baseline of thesis §4.1 (Naex, §2.6): LiDAR only, no static scans.
# Metres; the time budget is nbs.time_budget_s, so ESS and the baseline get the same time.
min_cluster_cells: 5      # 5 cells of 0.1 m = 0.5 m of frontier: shorter runs are LiDAR
                          #   noise or slits between objects the robot cannot look into
cost_offset_m: 1.0        # every goal costs a stop, a turn and a re-plan: about 1 s at
                          #   1 m/s; it also keeps reward/cost finite for a goal next door
goal_tolerance_m: 1.0     # frontier cells within 1 m of a failed or fruitless goal are not
                          #   targeted again: about the robot's footprint, so one dead spot
                          #   is not retried from a neighbouring cell
min_progress_cells: 10    # a goal reached with fewer than 10 newly known cells (0.1 m² of
                          #   floor) taught nothing: the unknown there is not visible from it
max_failures: 5           # five goals in a row the navigation gives up on: the map and the
                          #   hall disagree, stop rather than burn the budget
gathered_voxel_m: 0.02    # §4.1: the fine global map had ≈ 2 cm between points
volumetric: true          # once no 2D frontier is left, explore 3D frontiers until the time
                          #   budget is spent (equal time with ESS); false: stop there
min_cluster_voxels: 20    # 20 voxels of 0.1 m: smaller 3D clusters are LiDAR noise on
                          #   surfaces, not unseen volume
view_band_m: 4.0          # a 3D target is looked at from up to 4 m beyond the least distance
                          #   that puts it in the LiDAR's vertical field of view: closer
                          #   views are denser (0.7° at 4 m ≈ 5 cm)
