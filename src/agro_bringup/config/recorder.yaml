# Bag recorder (agro_bringup recorder): overrides of its parameter table
# (agro_bringup/recorder_node.py PARAMS, with defaults, ranges and units; its table in
# docs/PARAMETERS.md). Nothing is overridden by default; for example:
#   topics: [imu/data, mode, wheels/command]   # what to record (default: what agro report needs)
#   flush_period_s: 0.5       # wall-clock flush period [s]; a crash loses at most this
#   max_bag_duration_s: 10.0  # split into files of this much log time [s]; 0: one file
# `output` is left to its default, agro_<UTC timestamp> in the working directory;
# set it on the command line: --ros-args -p output:=my_throw
/**/recorder:
  ros__parameters: {}
