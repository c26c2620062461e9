# The paper's nominal controller (its Ref. 20): classical peak-to-peak state feedback, one
# common Lyapunov matrix, designed for the normal case only.
extends: base/paper_common.yaml
name: nominal_p2p
description: classical peak-to-peak controller for the normal case only (paper's nominal)
method: p2p
fault_set: ../fault_sets/normal_only.yaml
uncertainty: null
output: ../gains/nominal_p2p.json
