# Settings shared by the paper's designs (the files that `extends` this one).
model: ../../admire/admire_linear.json
fault_set: ../../fault_sets/paper.yaml

# Performance output z_a = [W_e int e; W_y y; W_u L u] (the paper leaves C_z, D_z unstated).
# gamma then bounds the peak of (alpha, beta) and of the delivered deflections for a unit-peak
# reference. Why these values:
# - outputs 1: alpha and beta in z_a with their own scale (rad per rad of reference);
# - deflections 0.3 on every surface: with weight 1 the elevons-out vertex's steady-state
#   canard demand sets gamma (3.11, the same for every lambda up to ~0.6), so the optimum is
#   flat and says nothing about the transient; at 0.3 that floor drops to ~1.04 and gamma
#   reflects the response. A 5 deg / 1 deg step then peaks at ~5 deg RC and ~8.6 deg LC
#   (the LC demand after the elevon outage is set by the physics), far from the 25 deg limit;
# - integral errors 0: weighting them slowed beta and added overshoot in the trials.
performance_weights:
  integral_error: [0, 0]
  outputs: [1, 1]
  deflections: [0.3, 0.3, 0.3, 0.3, 0.3, 0.3]

# lambda (1/s) is searched; its lower bound is a decay-rate requirement (every vertex's
# eigenvalues below -lambda/2). gamma grows with lambda here, so the search ends at the bound:
# 1.4 gives 5 % settling near 2.7 s (alpha) and 1.7 s (beta), as fast as the paper's 2.86 s /
# 3.12 s, measured on the linear model with the 0.05 s actuator lag.
lambda: {search: [1.4, 10.0], grid: 6, rtol: 0.05}

# Strictness: '< 0' is imposed as <= -margin I, '> 0' as >= margin I.
margin: 1.0e-6

# The paper's norm-bounded uncertainty [dA, dB] = D F [E1, E2], ||F|| <= 1 (Section 5).
# Used by Theorem 2; the other designs ignore it.
uncertainty:
  D: [[1, 0], [0, 1], [0, 0], [0, 0], [0, 0]]
  E1: [[-0.5, 0, 0, 0, 0], [0, 0.5, 0, 0, 0]]
  E2: [[-0.0005, -0.0005, -0.0005, -0.0005, -0.0005, -0.0005],
       [-0.001, -0.001, -0.001, -0.001, -0.001, -0.001]]

certificate: {hull_samples: 200, uncertainty_samples: 20, seed: 0}
