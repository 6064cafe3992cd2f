"""UM7 IMU: packet codec, device session, the node's ROS-free core, the um7_driver node."""
