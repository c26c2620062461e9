# The normal case alone: what the paper's nominal controller is designed for.
name: normal_only
cases:
  - {name: normal, effectiveness: [1, 1, 1, 1, 1, 1]}
