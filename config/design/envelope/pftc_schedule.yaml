# The gain-scheduled alternative to pftc_envelope.yaml: a Theorem 1 PFTC at each of the 28 grid
# points on the same fault set (22 cases) and the same decay requirement (lambda 0.65), each
# certified at its point; K interpolated bilinearly in (Mach, altitude) and checked between the
# points on interpolated models. Regenerate with
#   pftc-design config/design/envelope/pftc_schedule.yaml
extends: ../base/paper_common.yaml
name: pftc_schedule
description: Theorem 1 PFTC per grid point (normal + all single and double outages), scheduled bilinearly in Mach and altitude
method: theorem1
uncertainty: null
fault_set: ../../fault_sets/up_to_two_outages.yaml
lambda: {value: 0.65}
schedule: {grid: ../../admire/admire_linear_grid.json, design_point: [0.45, 3000], hull_samples: 50}
output: ../../gains/pftc_schedule.json
