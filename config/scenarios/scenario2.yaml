# Scenario 2 of the paper (Section 5.4): Scenario 1 with the norm-bounded model uncertainty
# [dA, dB] = D F(t) [E1, E2], ||F|| <= 1 (the paper's D, E1, E2). The paper does not say which F
# it simulated; each realisation below is a run. The report's Table 3 is the worst over the
# constant realisations; under a time-varying F the output never settles for good into a 5 %
# band (F keeps moving it), so those runs are summarised by their stability and their largest
# deviation instead.
name: scenario2
description: Scenario 1 with the paper's uncertainty; F = I, F = -I, random constant and time-varying F
duration: 20.0
control_rate: 100.0
integration_substeps: 2
references:
  - {output: alpha, start: 1.0, value_deg: 5.0}
  - {output: beta, start: 1.0, value_deg: 1.0}
faults:
  - {actuators: elevons, type: outage, start: 10.0}
actuators: {time_constant: 0.05, limit_deg: 25.0, rate_limit_deg_s: null}
sensors: {noise_std: [0, 0, 0, 0, 0], bias: [0, 0, 0, 0, 0], delay_steps: 0}
controller: {anti_windup: back_calculation, tracking_time: 0.5}
uncertainty:
  D: [[1, 0], [0, 1], [0, 0], [0, 0], [0, 0]]
  E1: [[-0.5, 0, 0, 0, 0], [0, 0.5, 0, 0, 0]]
  E2: [[-0.0005, -0.0005, -0.0005, -0.0005, -0.0005, -0.0005],
       [-0.001, -0.001, -0.001, -0.001, -0.001, -0.001]]
  realisations:
    - identity
    - minus_identity
    - {random_constant: {seed: 3}}      # spectral norm 1
    - {random_constant: {seed: 4}}
    - {random: {seed: 1, hold: 0.5}}    # F redrawn every 0.5 s, spectral norm 1
    - {random: {seed: 2, hold: 0.05}}   # and every 0.05 s
