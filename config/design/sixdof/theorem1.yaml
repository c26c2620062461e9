# The 6-DOF PFTC without uncertainty: Theorem 1 on the 6-DOF design model (base.yaml).
extends: base.yaml
name: sixdof_theorem1
description: 6-DOF PFTC, Theorem 1 on [alpha, beta, p, q, r, phi], alpha and bank integrated
method: theorem1
uncertainty: null
output: ../../gains/sixdof_theorem1.json
