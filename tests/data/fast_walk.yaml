# A quick version of walk_through for tests: warning at ~2 s, danger at ~5 s, clear at ~9 s.
name: fast_walk
cell: ../../configs/cell.yaml
duration_s: 60
seed: 1
persons:
  - name: operator
    waypoints:
      - {x_m: 4.6, y_m: 0.22, dwell_s: 1.5}
      - {x_m: 3.6, y_m: 0.22, speed_mps: 1.0, dwell_s: 2.0}
      - {x_m: 2.2, y_m: 0.22, speed_mps: 1.0, dwell_s: 2.0}
      - {x_m: 4.6, y_m: 0.22, speed_mps: 1.6}
