"""SBUS RC receiver: frame codec, the RC logic without ROS, the rc_bridge node."""
