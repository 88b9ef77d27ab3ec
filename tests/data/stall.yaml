# For the notify test: nobody in the fields; at 3 s one scan executes for 1.5 s (a stalled scan).
name: stall
cell: ../../configs/cell.yaml
duration_s: 60
seed: 1
persons:
  - name: observer
    waypoints:
      - {x_m: 4.6, y_m: 0.95, dwell_s: 100.0}
faults:
  - {kind: scan_overrun, start_s: 3.0, overrun_s: 1.5}
