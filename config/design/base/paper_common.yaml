# Settings shared by the paper's designs (the files that `extends` this one).
model: ../../admire/admire_linear.json
fault_set: ../../fault_sets/paper.yaml

# Performance output z_a = [W_e int e; W_y y; W_u L u] (the paper leaves C_z, D_z unstated).
# gamma then bounds the peak of (alpha, beta) and of the delivered deflections for a unit-peak
# reference. These weights and the lambda bound are the point of `pftc-sweep` (reports/sweep.md)
# that wins the most cells of Table 2 against the paper's proposed PFTC on Scenario 1 (10 won,
# 3 tied, 3 lost), of a 4 x 3 x 3 x 3 grid (canard weight x elevon weight x beta weight x
# lambda). Why they look as they do:
# - every cell it loses is a canard peak: the faster, better-damped responses that win the
#   time and overshoot rows are bought with canard deflection (about 12 deg before the failure
#   against the paper's 4.6); no point of the grid comes below 6 deg of canard, so those rows
#   conflict with the others on this model (whose A is not the paper's lost one);
# - with equal weights of 1 on all surfaces the elevons-out vertex's steady canard demand fixes
#   gamma at 3.11 for every lambda up to about 0.6: the optimum is flat and says nothing about
#   the transient. Weights of 0.1-0.3 keep gamma tied to the response;
# - integral errors 0: weighting them slowed beta and added overshoot in the trials.
performance_weights:
  integral_error: [0, 0]
  outputs: [1, 1]
  deflections: [0.1, 0.1, 0.3, 0.3, 0.3, 0.3]

# lambda (1/s) is searched; its lower bound is a decay-rate requirement (every vertex's
# eigenvalues below -lambda/2). gamma grows with lambda here, so the search ends at the bound,
# 1.8 (the sweep's choice; 2.0 is infeasible with these weights for Theorem 1).
lambda: {search: [1.8, 10.0], grid: 6, rtol: 0.05}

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
