# The mode manager's state (published transient-local on /mode).

uint8 GROUND = 0         # on the ground: teleop drives the wheels and steering
uint8 FREEFALL = 1       # airborne: the attitude controller owns wheels and steering
uint8 LANDING = 2        # impact detected: wheels stopped, waiting to settle
uint8 FAULT = 3          # IMU silent or a driver fault: zero torque until re-armed

std_msgs/Header header
uint8 state              # one of the constants above
bool armed               # false: nothing moves (zero torque, steering held)
string reason            # why the last transition happened, human readable
uint32 session           # random, nonzero, new at every mode manager start; the actuator
                         # writer copies it into its commands and the actuators obey only
                         # commands of the session of the live /mode (a replayed bag's
                         # commands carry an old one)
uint64 counter           # signed (a robot with a key): the mode manager's wall clock [ns],
                         # above the previous /mode's; 0 when unsigned (simulation)
uint8[32] mac            # HMAC-SHA256 under the robot key of the stream tag, session, counter,
                         # stamp, state, armed and reason, struct-packed
                         # (agro_control.signing.mode_bytes); all zero when unsigned. The
                         # actuators of a keyed robot obey only a /mode whose mac verifies,
                         # whose counter rises and that is less than 1 s old
