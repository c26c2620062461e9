# Classical peak-to-peak design on all vertices (one common Lyapunov matrix, no slack): the
# reference for the paper's Remark 2 (Theorem 1 is claimed less conservative than this).
extends: base/paper_common.yaml
name: p2p_all_vertices
description: classical peak-to-peak controller, common Lyapunov matrix over normal + elevons out
method: p2p
uncertainty: null
output: ../gains/p2p_all_vertices.json
