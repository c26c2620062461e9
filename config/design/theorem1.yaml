# The proposed PFTC without uncertainty: Theorem 1 of the paper on its fault set.
extends: base/paper_common.yaml
name: pftc_theorem1
description: Theorem 1 PFTC (vertex-dependent Y_i, common slack S), normal + elevons out
method: theorem1
uncertainty: null
output: ../gains/pftc_theorem1.json
