# Ground truth from the simulator about one landing (published on /sim/touchdown, once a
# landing is over: when the robot has been at rest for 0.2 s, or the sim's rest_limit_s
# after the first contact).
# Wheel order: [0] front_right, [1] front_left, [2] rear_left, [3] rear_right.

std_msgs/Header header                 # stamp = sim time of the first wheel contact
float64 release_time                   # sim time of release [s]
float64 touchdown_time                 # sim time of the first wheel contact [s]
float64 roll                           # base roll at first contact [rad]
float64 pitch                          # base pitch at first contact [rad]
geometry_msgs/Vector3 angular_velocity # base body rate at first contact [rad/s]
uint8 first_wheel                      # index of the first wheel to touch (order above);
                                       # 255 when a body part touched first
string first_wheel_name                # its name, e.g. front_right ('' for 255)
float64[4] contact_time                # sim time each wheel first touched [s]; NaN: never
float64 contact_spread                 # last minus first wheel contact time [s]
float64 peak_accel_g                   # peak |base acceleration| after contact [g]
float64 max_penetration                # deepest wheel penetration into the floor [m]
float64[4] peak_wheel_force            # each wheel's peak contact force after contact [N]
string body_strike                     # the body part (not a tyre) that struck hardest:
                                       # chassis, tail_pillar, handle, steering_module; '' none
float64 body_strike_force              # its peak contact force [N] (0: none)
float64 rest_time                      # sim time the robot came to rest [s]; NaN: still moving
