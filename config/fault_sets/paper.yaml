# The paper's fault set (Section 5): the normal case and the four elevons in outage.
# Effectiveness per actuator [RC, LC, ROE, RIE, LIE, LOE]: 1 healthy, 0 outage.
name: paper
description: normal + elevons out (the scenario's failure at 10 s)
cases:
  - {name: normal, effectiveness: [1, 1, 1, 1, 1, 1]}
  - {name: elevons_out, effectiveness: [1, 1, 0, 0, 0, 0]}
