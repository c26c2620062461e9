# A node's refusal counts of flight messages (admire_sim_ros.ros.graph.flight_auth), the ones
# its /diagnostics status shows, for the recorder's summary: tagged with the run's key, so that
# a process without it can neither hide refusals nor invent them. Parallel arrays, one entry
# per topic and reason counted.
std_msgs/Header header     # stamp: the aircraft's time of the report
string node                # the node's fully qualified name
uint64 started             # ns: the node's wall clock when it started (a node started again
                           # reports anew; the recorder adds up each start's counts)
uint64 sequence            # ns: the node's wall clock at the report, newer each report: the
                           # tag's period
string[] topics            # fully qualified topic names
string[] reasons           # untagged | bad tag | replay | wrong period
uint32[] counts            # each since the node started
uint8[16] tag              # flight tag (admire_sim_ros.flight_tags); the last field
