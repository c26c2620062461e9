# The paper's second baseline (its Ref. 7, Liao, Wang & Yang 2002, as reconstructed in the
# docs/design.md): reliable LQ/H-infinity tracking with one common Lyapunov matrix. LQ guaranteed cost
# in the normal mode, H-infinity bound from y_r to z_a (the same z_a as the other designs) in
# the fault modes; minimise g + rho trace(Z), g = gamma_inf^2, Z >= Q^-1.
extends: base/paper_common.yaml
name: lq_hinf_pftc
description: reliable LQ/H-infinity passive FTC (common Lyapunov matrix), normal + elevons out
method: lq_hinf
uncertainty: null
lq_hinf:
  # LQ weights on x_a = [int e_alpha, int e_beta, alpha, beta, p, q, r] and on u (SI units).
  state_weights: [10, 10, 1, 1, 0.1, 0.1, 0.1]
  input_weights: [1, 1, 1, 1, 1, 1]
  rho: 1.0
  # Same guaranteed decay as the PFTC's lambda lower bound (1.8 / 2 = 0.9 1/s).
  min_decay_rate: 0.9
output: ../gains/lq_hinf_pftc.json
