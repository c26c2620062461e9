# Scenario 1 of the paper (Section 5.3): no model uncertainty. References alpha 5 deg and beta
# 1 deg (steps from trim at 1 s); the four elevons fail completely (outage) at 10 s; 20 s.
name: scenario1
description: alpha 5 deg / beta 1 deg steps at 1 s, elevon outage at 10 s, no uncertainty
duration: 20.0          # s
control_rate: 100.0     # Hz
integration_substeps: 2 # RK4 steps per control period (5 ms; converged, see the tests)
references:
  - {output: alpha, start: 1.0, value_deg: 5.0}
  - {output: beta, start: 1.0, value_deg: 1.0}
faults:
  - {actuators: elevons, type: outage, start: 10.0}
actuators: {time_constant: 0.05, limit_deg: 25.0, rate_limit_deg_s: null}
sensors: {noise_std: [0, 0, 0, 0, 0], bias: [0, 0, 0, 0, 0], delay_steps: 0}
controller: {anti_windup: back_calculation, tracking_time: 0.5}
