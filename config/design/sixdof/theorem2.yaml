# The 6-DOF PFTC robust to the paper's norm-bounded uncertainty: Theorem 2 (corrected form) on
# the 6-DOF design model (base.yaml).
extends: base.yaml
name: sixdof_theorem2
description: 6-DOF PFTC, Theorem 2 on [alpha, beta, p, q, r, phi], alpha and bank integrated
method: theorem2
output: ../../gains/sixdof_theorem2.json
