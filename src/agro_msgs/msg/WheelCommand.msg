# Setpoints for the four hub motors.
# Wheel order: [0] front_right, [1] front_left, [2] rear_left, [3] rear_right.
# Signs: "drive-forward" convention, positive drives the robot forward when the wheel's
# steering angle is 0, for all four wheels. Motor mirroring is the driver's business.
# header.stamp: the stamp of the IMU sample this command answers (the controllers'
# convention), or the node clock for commands not driven by the IMU.

uint8 MODE_TORQUE = 0    # setpoint is a wheel torque [N m]
uint8 MODE_VELOCITY = 1  # setpoint is a wheel spin speed [rad/s]

std_msgs/Header header
uint8 mode               # MODE_TORQUE or MODE_VELOCITY
float64[4] setpoint      # [N m] in MODE_TORQUE, [rad/s] in MODE_VELOCITY, wheel order above
uint32 session           # agro_msgs/Mode.session of the /mode this command was made under
uint64 counter           # signed: the writer's wall clock [ns], above its previous command's;
                         # 0 when unsigned (simulation)
uint8[32] mac            # HMAC-SHA256 under the robot key of the stream tag, session, counter,
                         # stamp, mode and setpoint (agro_control.signing.wheel_bytes); all zero
                         # when unsigned. A keyed driver refuses unsigned, mis-signed, replayed
                         # (counter not rising) and stale (over 1 s) commands
