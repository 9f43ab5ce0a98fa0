# People in the simulated hall (ess.sim.people), none by default. They are vertical
# cylinders the LiDAR sees (its rays end on the nearer of a person and the hall); the TLS
# does not (see the README: the operator stands behind the scanner, walkers are streaks a
# registration removes), and the navigation does not stop for them.
operator: false           # an operator follows the robot (§3.4.3: why the 60° / 2 m filter is)
operator_distance_m: 1.5  #   this far behind it along the path it drove (inside 2 m)
walkers: 0                # people walking to and fro across the hall on random routes
walker_speed_m_s: 1.2     #   a walking pace (pedestrian studies: 1.2–1.4 m/s)
min_route_m: 6.0          #   a route (shortest path between two free cells) is this long at least
radius_m: 0.25            # a person: 0.5 m wide (shoulders) ...
height_m: 1.8             # ... and 1.8 m tall
