# Mode manager (agro_control mode_manager): freefall detection, landing, teleop on the ground.
# Overrides of its parameter table (agro_control/mode_manager.py PARAMS: every parameter with
# its default, unit and range, docs/PARAMETERS.md; the node refuses a name it does not
# declare and a value out of range). Units are in the names. |f| is the IMU's measured
# specific force: ~9.8 m/s^2 at rest, ~0 in free fall, >= g when braking hard.
#
# Why the defaults are what they are (freefall detection): at release |f| drops from ~g to
# ~0 within one sample, so the detection delay is the debounce plus at most one IMU period:
# 40 ms + 5 ms at 200 Hz, inside the 50 ms budget (each 10 ms costs 1/3-1/2 deg at
# touchdown). 0.3 g (freefall_threshold_m_s2 3.0) sits far above IMU noise (~0.1 m/s^2).
# The debounce (freefall_debounce_s 0.04) is set by real hops on the ground: braking hard
# over 5 cm x 0.5 m bumps throws the robot into flights (all four wheels off the floor) of
# up to 30 ms at 2.5 m/s and 35 ms at 3 m/s (tools/detector_study.py, 8 seeds each), and no
# test on |f| (a tighter threshold, a running mean, a CUSUM) tells their first 35 ms from a
# fall; 40 ms rides out every drive up to 3 m/s, 35 ms does not (test_detector_limits.py).
# PX4's 0.3 s debounce would eat 3/4 of a 0.4 s fall.
# But a hop needs motion first: in those 128 drives the robot was never still (|omega| <
# 0.2 rad/s and ||f| - g| < 1 m/s^2) for more than one sample (5 ms) up to any dip below
# the threshold. So a fall from a still hold (freefall_still_time_s 0.2 s of stillness up to the
# first sample below the threshold: a fixture, a hand held still, standing) waits only
# freefall_still_debounce_s (10 ms): the paper's drop lands 0.31 deg off with pd instead of
# 1.06. After an arm swing, braking or a bump the 40 ms stand. freefall_still_time_s 0
# gives back the 40 ms for every fall.
#
# Nothing is overridden by default; for example:
#   max_speed_m_s: 3.0            # a slower teleop limit for a first drive [m/s]
#   driver_nodes: [um7_driver, odrive_front, odrive_rear, servo_driver, rc_bridge]
#                                 # ERROR /diagnostics from these nodes is a driver fault
# armed_on_start is refused without use_sim_time (the simulation launch sets it).
/**/mode_manager:
  ros__parameters: {}
