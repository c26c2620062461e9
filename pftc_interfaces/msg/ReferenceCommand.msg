# An operator's reference for the controller (reference_source:=topic; the pftc-reference
# command sends one): the [alpha, beta] it tracks from the next measurement on, in rad from
# trim, within +-20 deg (pftc_ros.reference). Tagged with the run's key like the flight topics;
# the tag's period is the stamp in ns (a newer one each command), so a replay is refused.
std_msgs/Header header     # stamp: the sender's wall clock (ns since the Unix epoch) when sent
float64 alpha              # rad from trim, angle of attack
float64 beta               # rad from trim, sideslip
uint8[16] tag              # flight tag (admire_sim_ros.flight_tags), period the stamp in ns;
                           # the last field
