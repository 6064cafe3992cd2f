# Steering angle setpoints for the four wheel modules.
# Wheel order: [0] front_right, [1] front_left, [2] rear_left, [3] rear_right.
# Angle delta_i: rotation about base_link +z of the wheel's rolling direction away from +x;
# 0 = all wheels roll forward, positive is counter-clockwise seen from above.

std_msgs/Header header
float64[4] angle         # steering angles [rad], wheel order above
uint32 session           # agro_msgs/Mode.session of the /mode this command was made under
uint64 counter           # signed: the writer's wall clock [ns], above its previous command's;
                         # 0 when unsigned (simulation)
uint8[32] mac            # HMAC-SHA256 under the robot key of the stream tag, session, counter,
                         # stamp and angle (agro_control.signing.steering_bytes); all zero when
                         # unsigned. A keyed driver refuses unsigned, mis-signed, replayed and
                         # stale commands
