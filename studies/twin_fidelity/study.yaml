# References of the twin-fidelity study: the two shipped ones and ten fresh random-waypoint
# references of each kind (seeds other than the shipped ones, same generator settings).
# Every other section is the built-in default, i.e. configs/paper.yaml.
references:
  - {name: short_30s, kind: csv, path: ../../trajectories/short_30s.csv}
  - {name: long_120s, kind: csv, path: ../../trajectories/long_120s.csv}
  - {name: short_s101, kind: waypoints, duration_s: 30, seed: 101, segment_min_s: 1.0, segment_max_s: 2.5}
  - {name: short_s102, kind: waypoints, duration_s: 30, seed: 102, segment_min_s: 1.0, segment_max_s: 2.5}
  - {name: short_s103, kind: waypoints, duration_s: 30, seed: 103, segment_min_s: 1.0, segment_max_s: 2.5}
  - {name: short_s104, kind: waypoints, duration_s: 30, seed: 104, segment_min_s: 1.0, segment_max_s: 2.5}
  - {name: short_s105, kind: waypoints, duration_s: 30, seed: 105, segment_min_s: 1.0, segment_max_s: 2.5}
  - {name: short_s106, kind: waypoints, duration_s: 30, seed: 106, segment_min_s: 1.0, segment_max_s: 2.5}
  - {name: short_s107, kind: waypoints, duration_s: 30, seed: 107, segment_min_s: 1.0, segment_max_s: 2.5}
  - {name: short_s108, kind: waypoints, duration_s: 30, seed: 108, segment_min_s: 1.0, segment_max_s: 2.5}
  - {name: short_s109, kind: waypoints, duration_s: 30, seed: 109, segment_min_s: 1.0, segment_max_s: 2.5}
  - {name: short_s110, kind: waypoints, duration_s: 30, seed: 110, segment_min_s: 1.0, segment_max_s: 2.5}
  - {name: long_s201, kind: waypoints, duration_s: 120, seed: 201, segment_min_s: 1.5, segment_max_s: 4.0}
  - {name: long_s202, kind: waypoints, duration_s: 120, seed: 202, segment_min_s: 1.5, segment_max_s: 4.0}
  - {name: long_s203, kind: waypoints, duration_s: 120, seed: 203, segment_min_s: 1.5, segment_max_s: 4.0}
  - {name: long_s204, kind: waypoints, duration_s: 120, seed: 204, segment_min_s: 1.5, segment_max_s: 4.0}
  - {name: long_s205, kind: waypoints, duration_s: 120, seed: 205, segment_min_s: 1.5, segment_max_s: 4.0}
  - {name: long_s206, kind: waypoints, duration_s: 120, seed: 206, segment_min_s: 1.5, segment_max_s: 4.0}
  - {name: long_s207, kind: waypoints, duration_s: 120, seed: 207, segment_min_s: 1.5, segment_max_s: 4.0}
  - {name: long_s208, kind: waypoints, duration_s: 120, seed: 208, segment_min_s: 1.5, segment_max_s: 4.0}
  - {name: long_s209, kind: waypoints, duration_s: 120, seed: 209, segment_min_s: 1.5, segment_max_s: 4.0}
  - {name: long_s210, kind: waypoints, duration_s: 120, seed: 210, segment_min_s: 1.5, segment_max_s: 4.0}
