# The active actuator faults, per actuator (order RC, LC, ROE, RIE, LIE, LOE).
std_msgs/Header header
float64[6] effectiveness           # 1 healthy, 0 outage, between: loss of effectiveness
bool[6] stuck
bool[6] hardover
float64[6] hardover_position       # rad
string[] active                    # one line per active fault, for people
