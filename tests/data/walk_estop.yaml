# For the OPC UA test: a person waits 6 s, walks into the left protective field and out again
# (danger from about 7 s), then the e-stop is pressed for 0.5 s at 11 s (a fault latched until Reset).
name: walk_estop
cell: ../../configs/cell.yaml
duration_s: 60
seed: 1
persons:
  - name: operator
    waypoints:
      - {x_m: 4.6, y_m: 0.22, dwell_s: 6.0}
      - {x_m: 2.2, y_m: 0.22, speed_mps: 1.6, dwell_s: 1.0}
      - {x_m: 4.6, y_m: 0.22, speed_mps: 1.6}
faults:
  - {kind: estop, start_s: 11.0, duration_s: 0.5}
