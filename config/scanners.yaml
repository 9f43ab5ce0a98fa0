# Scanner models (thesis §2.2.2, §2.2.3, §2.3). `tls` and `lidar` name the default presets;
# a user config may name another preset (`tls: BLK360-0.03`) or override single keys.
# Angles in degrees; elevations are measured from the horizon (+90 = zenith), so the polar
# angle φ of Eqs. 3.3–3.5 is 90 − elevation. Ranges and heights in metres.
tls: BLK360-0.05    # medium resolution: the thesis' simulated scanner (§2.3) and Tab. 4.6
lidar: Ouster-OS0   # the robot's navigation LiDAR (§2.2.3)

presets:
  BLK360-0.05: &blk360       # Leica BLK360, medium mode; the others inherit from it
    h_fov_deg: 360.0          # rotating head: full turn (§2.2.2, "360° × 300°" datasheet)
    v_min_deg: -60.0          # 300° vertical sweep over the zenith = 150° each side of it,
    v_max_deg: 90.0           #   i.e. elevations −60°…+90° (a 60° blind cone under the tripod)
    h_step_deg: 0.05          # medium mode: 10 mm @ 10 m ≈ 0.05° (§2.2.2)
    v_step_deg: 0.05          # "in both directions" (§2.2.2)
    min_range_m: 0.6          # §2.2.2: measures from 0.6 m …
    max_range_m: 60.0         # … up to 60 m
    range_noise_m: 0.004      # σ of range: 4 mm @ 10 m (§2.2.2); taken as constant because
    range_noise_far_m: 0.004  #   the thesis gives no figure for other distances
    # scan time ≈ points / 350 000 pts/s (§2.2.2) + 120 s for HDR images, start and settle;
    # medium: 7200 × 3000 points → 62 s + 120 s ≈ 3 min, about what Leica gives for a full
    # dome with HDR images; the thesis only says "several minutes"
    scan_duration_s: 180.0    # (the rule above)
    height_m: 1.0             # sensor above the floor on the Husky mount (Tab. 4.6: 1 m;
                              #   Tab. 4.4 shows 0.8 m and 1 m give the same coverage)
  BLK360-0.03:                # Leica BLK360, high mode
    <<: *blk360               # everything as medium except:
    h_step_deg: 0.03          # high mode: 5 mm @ 10 m ≈ 0.03° (§2.2.2)
    v_step_deg: 0.03          # "in both directions" (§2.2.2)
    scan_duration_s: 290.0    # 12000 × 5000 points → 171 s + 120 s (rule above)
  BLK360-0.11:                # Leica BLK360, low mode
    <<: *blk360               # everything as medium except:
    h_step_deg: 0.11          # low mode: 20 mm @ 10 m ≈ 0.11° (§2.2.2)
    v_step_deg: 0.11          # "in both directions" (§2.2.2)
    scan_duration_s: 130.0    # 3270 × 1360 points → 13 s + 120 s (rule above)
  Ouster-OS0:                 # Ouster OS0 (§2.2.3), the navigation LiDAR
    h_fov_deg: 360.0          # spinning LiDAR, full turn
    v_min_deg: -45.0          # OS0: 90° vertical field of view, symmetric about the horizon
    v_max_deg: 45.0           #   (−45°…+45°)
    h_step_deg: 0.2           # §2.2.3: horizontal resolution 0.2°
    v_step_deg: 0.7           # §2.2.3: vertical resolution 0.7°
    min_range_m: 0.3          # §2.2.3: measurable from 0.3 m …
    max_range_m: 50.0         # … up to 50 m
    range_noise_m: 0.015      # §2.2.3: precision 1.5 cm near …
    range_noise_far_m: 0.05   # … to 5 cm far (linear in range in between)
    scan_duration_s: 0.1      # 10 Hz (§2.2.3)
    height_m: 0.7             # on the sensor rack below the TLS (§2.2.4); an estimate, the
                              #   thesis gives no figure
