# The gain-scheduled alternative to pftc_envelope.yaml: a Theorem 1 PFTC at each of the 28 grid
# points on the same fault set (22 cases), each certified at its point; K interpolated
# bilinearly in (Mach, altitude) and checked between the points on interpolated models.
# lambda 1.8 at every point, the design point's own decay requirement (eigenvalues left of
# -0.9 1/s): feasible point by point (gamma 3.82 at Mach 0.3 / 7000 m), while one K over the
# whole envelope reaches only lambda 0.654. With lambda 0.65 here too the points' gammas were
# smaller (1.32-2.22) but the design point's response slow (alpha settling 5.7 s) and hard on
# the canards (21.8 deg): nothing asked for speed. Regenerate with
#   pftc-design config/design/envelope/pftc_schedule.yaml
extends: ../base/paper_common.yaml
name: pftc_schedule
description: Theorem 1 PFTC per grid point (normal + all single and double outages), scheduled bilinearly in Mach and altitude
method: theorem1
uncertainty: null
fault_set: ../../fault_sets/up_to_two_outages.yaml
lambda: {value: 1.8}
schedule: {grid: ../../admire/admire_linear_grid.json, design_point: [0.45, 3000], hull_samples: 50}
output: ../../gains/pftc_schedule.json
