# For the HMI's browser test: a person waits 8 s outside (the browser starts meanwhile), walks
# into the left protective field and out again (danger from about 9 s to 14 s, clear by about 15 s),
# then the e-stop is pressed for 0.5 s at 17 s and its fault stays latched until a Reset.
name: hmi_walk
cell: ../../configs/cell.yaml
duration_s: 60
seed: 1
persons:
  - name: operator
    waypoints:
      - {x_m: 4.6, y_m: 0.22, dwell_s: 8.0}
      - {x_m: 2.2, y_m: 0.22, speed_mps: 1.6, dwell_s: 4.0}
      - {x_m: 4.6, y_m: 0.22, speed_mps: 1.6}
faults:
  - {kind: estop, start_s: 17.0, duration_s: 0.5}
