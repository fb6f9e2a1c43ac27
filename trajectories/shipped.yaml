# The two shipped references (paper Sec. IV: a 30 s one with rapid changes and a
# 120 s one with gradual changes). The CSVs beside this file were written by
#   pneubend references trajectories/shipped.yaml --out trajectories --force
# and a test checks that they still match it.
references:
  - name: short_30s
    kind: waypoints
    duration_s: 30
    seed: 1
    start_deg: 0
    low_deg: 5
    high_deg: 55
    min_swing_deg: 10
    segment_min_s: 1.0
    segment_max_s: 2.5
  - name: long_120s
    kind: waypoints
    duration_s: 120
    seed: 2
    start_deg: 0
    low_deg: 5
    high_deg: 55
    min_swing_deg: 10
    segment_min_s: 1.5
    segment_max_s: 4.0
