# Normal plus every outage of one or two actuators that leaves the augmented plant stabilisable
# and both outputs trackable (the others are reported with the reason).
name: up_to_two_outages
enumerate_outages: {max_failed: 2}
