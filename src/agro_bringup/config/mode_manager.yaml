# Mode manager (agro_control mode_manager): freefall detection, landing, teleop on the ground.
mode_manager:
  ros__parameters:
    freefall_threshold_m_s2: 3.0        # |specific force| below this counts as falling
    freefall_debounce_s: 0.02           # ... for this long before FREEFALL
    impact_threshold_m_s2: 25.0         # |specific force| above this in FREEFALL = impact
    contact_threshold_m_s2: 7.0         # |specific force| above this ...
    contact_debounce_s: 0.05            # ... for this long in FREEFALL = sustained ground contact
    settle_rate_rad_s: 0.5              # LANDING -> GROUND once |body rate| stays below this
    settle_time_s: 0.15                 # ... for this long
    imu_timeout_s: 0.04                 # IMU silent this long -> FAULT
    cmd_vel_timeout_s: 0.5              # stale /cmd_vel -> stop
    max_speed_m_s: 11.4                 # teleop speed limit
    steering_slowdown_rad: 0.35         # wheels slow down while steering is this far from target
    armed_on_start: false               # true only for simulation
    mode_rate_hz: 2.0                   # steady /mode republish rate
