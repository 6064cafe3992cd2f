"""AGRO hardware drivers: UM7 IMU, ODrive motors, Maestro steering servos, SBUS RC receiver."""
