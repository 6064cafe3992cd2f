"""Pololu Maestro steering servos: Set Target codec, the servo_driver node."""
