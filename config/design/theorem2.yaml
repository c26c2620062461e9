# The proposed PFTC robust to the paper's norm-bounded uncertainty: Theorem 2 (corrected form).
extends: base/paper_common.yaml
name: pftc_theorem2
description: Theorem 2 PFTC (Petersen's lemma, linear in epsilon), normal + elevons out
method: theorem2
output: ../gains/pftc_theorem2.json
