# The faults the fault injector holds (scheduled, active or ended), for the actuators node.
# Parallel arrays, one entry per fault on one actuator. Times in s (simulated time in lockstep);
# end is +inf for a permanent fault. Encoded and decoded by admire_sim_ros.ros_util
# (fault_list_msg, faults_from_fault_list); the actuators refuse a list that does not validate,
# and one whose tag does not verify with the run's key or whose sequence is not newer.
std_msgs/Header header
uint64 sequence            # the injector's wall clock at publication, ns: newer each list
string tag                 # HMAC-SHA256 over topic, sequence, stamp and arrays (fault_auth)
uint32[] ids
uint8[] actuators          # index into RC, LC, ROE, RIE, LIE, LOE
string[] types             # outage | loss_of_effectiveness | stuck | hardover
float64[] start
float64[] end
float64[] values           # remaining effectiveness, or hardover deflection in rad; 0 otherwise
