# The mobile platform: a Clearpath Husky (thesis §2.2.1). Metres, seconds.
length_m: 1.0            # footprint ≈ 1.0 × 0.7 m (DESIGN.md, rounded up)
width_m: 0.7             #   (Clearpath's datasheet: 0.99 × 0.67 m)
# Obstacle inflation (§3.3.1 "safety margin between the robot and the obstacle"). The Husky
# is skid-steered and turns on the spot at an SP, so the circumscribed circle (half the
# footprint diagonal, 0.61 m) must be free, plus a margin: 0.61 + 0.05 = 0.66 m.
safety_margin_m: 0.05    # localisation error ≈ 3 cm (§4.1) + the half-cell rounding of 0.1 m cells
inflation_radius_m: null # null: half the diagonal + safety_margin_m; a number overrides both
speed_m_s: 1.0           # §2.2.1: "up to 1 m/s"; used for the mission-time estimate
accel_m_s2: 3.0          # §2.2.1: maximum acceleration 3 m/s²
# Localisation error of the simulated robot (N(0, σ) per pose, no drift): the models are
# built from the poses it believes, the sensors measure from the true ones. 0 = perfect.
pose_noise_xy_m: 0.0     # the thesis measured ≈ 3 cm (§4.1)
pose_noise_yaw_deg: 0.0  # degrees (σ of the heading)
stuck_timeout_s: 10.0     # navigation: no progress this long = stuck (Nav2's progress
                          #   checker: movement_time_allowance 10 s by default)
