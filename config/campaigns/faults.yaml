# The default fault campaign (pftc-campaign, run by ./run.sh): the paper's five committed designs
# on the linear ADMIRE, 2,000 sampled scenarios each (10,000 runs). Paths are relative to this
# file; value specs: a value, a list (one of them), {choice: [...], weights: [...]} or
# {uniform: [low, high]}. See pftc_ros/campaign/spec.py.
name: faults
description: >-
  The five committed designs against sampled actuator faults (outage, loss of effectiveness,
  stuck, hardover; up to two in sequence, some intermittent, some present from the start),
  constant and time-varying model uncertainty, and alpha/beta steps and doublets, on the linear
  ADMIRE at Mach 0.45 / 3000 m.
seed: 1
samples: 2000            # every controller flies every sample
chunk_size: 1000         # samples per task (x 5 controllers): fixed here, so rows do not
                         # depend on the workers; 1,000: one task per worker of 2, batches of
                         # 1,000 runs (500: 34,400 runs/min in one process, 1,000: 50,700)
model: ../admire/admire_linear.json
aero_schedule: ../admire/aero_schedule.json   # the 6-DOF, for plant: sixdof
controllers:
  - ../gains/pftc_theorem1.json
  - ../gains/pftc_theorem2.json
  - ../gains/nominal_p2p.json
  - ../gains/p2p_all_vertices.json
  - ../gains/lq_hinf_pftc.json
run:
  duration: 20.0         # s
  control_rate: 100.0    # Hz
  integration_substeps: 2
  actuators: {time_constant: 0.05, limit_deg: 25.0}
  controller: {anti_windup: back_calculation, tracking_time: 0.5}
plant: linear            # or [linear, sixdof]
faults:
  count: {choice: [0, 1, 2], weights: [1, 6, 3]}       # faults per run, in sequence
  type: [outage, loss_of_effectiveness, stuck, hardover]
  max_failed: 2          # actuator sets: every admissible outage of up to 2 (faults.enumerate_outages)
  extra_sets: [elevons]  # and the paper's fault case, the four elevons together,
  extra_weight: 0.25     # drawn with this probability
  effectiveness: [0.1, 0.3, 0.5, 0.7]                  # loss_of_effectiveness: what remains
  hardover_deg: {uniform: [-10.0, 10.0]}
  at_start: 0.3          # probability that the first fault is there from t = 0
  onset: {uniform: [3.0, 12.0]}                        # s
  intermittent: 0.2      # probability that a fault lasts `duration` only
  duration: {uniform: [0.5, 3.0]}                      # s
uncertainty:
  kind: {choice: [none, constant, time_varying], weights: [6, 3, 1]}
  # the paper's [dA, dB] = D F [E1, E2] (config/design/base/paper_common.yaml)
  D: [[1, 0], [0, 1], [0, 0], [0, 0], [0, 0]]
  E1: [[-0.5, 0, 0, 0, 0], [0, 0.5, 0, 0, 0]]
  E2: [[-0.0005, -0.0005, -0.0005, -0.0005, -0.0005, -0.0005],
       [-0.001, -0.001, -0.001, -0.001, -0.001, -0.001]]
  pool: 6                # constant F: I, -I and 4 random of spectral norm 1
  hold: [0.05, 0.5]      # s, a time-varying F is redrawn every hold
manoeuvre:
  kind: [step, doublet]  # a doublet: +A at start, -2A at start + width, +A at start + 2 width
  start: {uniform: [0.5, 2.0]}
  alpha_deg: {uniform: [-3.0, 6.0]}   # signed amplitudes (alpha trim 3.74 deg; the data end at -4 deg)
  beta_deg: {uniform: [-2.0, 2.0]}
  sign: positive         # [positive, negative] flips both at random
  width: {uniform: [1.0, 3.0]}
score: {band: 0.05, return_within: 5.0}
