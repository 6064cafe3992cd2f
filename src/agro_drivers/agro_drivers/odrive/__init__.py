"""ODrive 0.5.x motor boards: ASCII codec, device session, the odrive_driver node."""
