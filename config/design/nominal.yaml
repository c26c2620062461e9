# The paper's nominal controller (its Ref. 20): classical peak-to-peak state feedback, one
# common Lyapunov matrix, designed for the normal case only.
#
# Its weights are its own: every surface weighted alike (0.3) and lambda from 1.4 1/s, a
# controller that shares the work between canards and elevons as the paper's nominal does
# (its canard peaks are 3.3 / 4.3 deg here, the paper's 2.2 / 5.4). With the PFTC's cheap-canard
# weights (base/paper_common.yaml) a normal-case design leans on the canards and happens to
# survive the elevon outage (measured: alpha within 4.26 ... 5.00 deg after it), which is not
# what the paper's nominal controller does: fault tolerance by luck of the weighting, with no
# guarantee for the elevons-out case.
extends: base/paper_common.yaml
name: nominal_p2p
description: classical peak-to-peak controller for the normal case only (paper's nominal)
method: p2p
fault_set: ../fault_sets/normal_only.yaml
uncertainty: null
performance_weights:
  integral_error: [0, 0]
  outputs: [1, 1]
  deflections: [0.3, 0.3, 0.3, 0.3, 0.3, 0.3]
lambda: {search: [1.4, 10.0], grid: 6, rtol: 0.05}
output: ../gains/nominal_p2p.json
