# The faults the fault injector holds (scheduled, active or ended), for the actuators node.
# Parallel arrays, one entry per fault on one actuator. Times in s (simulated time in lockstep);
# end is +inf for a permanent fault. Encoded and decoded by admire_sim_ros.ros_util
# (fault_list_msg, faults_from_fault_list); the actuators refuse a list that does not validate.
std_msgs/Header header
uint32[] ids
uint8[] actuators          # index into RC, LC, ROE, RIE, LIE, LOE
string[] types             # outage | loss_of_effectiveness | stuck | hardover
float64[] start
float64[] end
float64[] values           # remaining effectiveness, or hardover deflection in rad; 0 otherwise
