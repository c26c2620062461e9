# One control period of the flight, from Unit 1 (the aircraft and its control loop) to Unit 2
# (the recorder and the viz bridge), as the paper's simulation computer sent the flight to its
# visualisation computer: one message per period instead of five topics. The plant publishes
# it when the period's surface stages arrive (they carry the controller's and the actuators'
# part). SI units and radians (REP 103). Decoded by admire_sim_ros.ros.messages.frame_of.
std_msgs/Header header     # stamp: the period's start t_k
AeroState state            # the true state at t_k
bool frame                 # false: the state alone (realtime: no stages came for the period,
                           # e.g. before the controller's first command); the rest NaN
float64[2] reference       # rad from trim: the [alpha, beta] reference the controller tracked
float64[6] command         # rad: the controller's surface commands (RC, LC, ROE, RIE, LIE, LOE)
float64[6] position        # rad: the surface positions at t_k
FaultState faults          # the faults in force over the period
