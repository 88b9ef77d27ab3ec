# Every fault kind of the fault plan, one after the other, each followed by a Reset press once
# its cause is gone (docs/scenarios.md: what each kind does to the device, what the program
# should detect and do). A person stands beside the corridor, in the camera's view but outside
# every scanner field and farther than camera.warning_distance_m from the robot: the camera
# frames are valid and put no bound on the speed, so a camera fault shows as a change.
# A tester proves the repair of each OSSD channel fault the way a commissioning engineer does:
# walks into that scanner's protective field and out again before pressing Reset (PLCopen
# SF_Equivalent leaves its error only after both channels have been inactive once).
# tests/sim/test_fault_catalogue.py checks each reaction against its bound.
name: fault_catalogue
cell: ../cell.yaml
duration_s: 72
seed: 11
persons:
  - name: observer
    start: {x_m: 2.6, y_m: 0.95, heading_rad: 3.1416}
    timeline:
      - stand: {duration_s: 200}
  - name: tester
    start: {x_m: 4.3, y_m: 0.22, heading_rad: 3.1416}
    timeline:
      - stand: {duration_s: 4.0}                            # outside every field
      - walk: {x_m: 2.9, y_m: 0.22, speed_mps: 1.6}          # through the left protective field
      - walk: {x_m: 4.3, y_m: 0.22, speed_mps: 1.6}
      - walk: {x_m: 4.3, y_m: -0.22, speed_mps: 1.0}
      - stand: {duration_s: 7.81}
      - walk: {x_m: 2.9, y_m: -0.22, speed_mps: 1.6}         # through the right protective field
      - walk: {x_m: 4.3, y_m: -0.22, speed_mps: 1.6}
      - stand: {duration_s: 200}
faults:
  - {kind: ossd_stuck_low, start_s: 2.0, duration_s: 2.0, device: scanner_left, channel: b}
  - {kind: reset_edge, start_s: 6.0}
  - {kind: ossd_stuck_high, start_s: 7.0, duration_s: 2.0, device: scanner_left, channel: a}
  - {kind: reset_edge, start_s: 10.0}
  - {kind: discrepancy, start_s: 12.0, duration_s: 2.0, device: scanner_right, channel: b}
  - {kind: reset_edge, start_s: 16.0}
  - {kind: test_pulse_missing, start_s: 17.0, duration_s: 2.0, device: scanner_right}
  - {kind: reset_edge, start_s: 20.0}
  - {kind: scanner_frozen, start_s: 22.0, duration_s: 2.0, device: scanner_left}
  - {kind: reset_edge, start_s: 25.0}
  - {kind: scanner_dropout, start_s: 27.0, duration_s: 2.0, device: scanner_right}
  - {kind: reset_edge, start_s: 30.0}
  - {kind: field_set_wrong, start_s: 32.0, duration_s: 2.0, device: scanner_left}
  - {kind: reset_edge, start_s: 35.0}
  - {kind: camera_dropout, start_s: 37.0, duration_s: 1.5}
  - {kind: camera_frozen, start_s: 40.0, duration_s: 1.5}
  - {kind: camera_nan, start_s: 43.0, duration_s: 1.5}
  - {kind: camera_latency, start_s: 46.0, duration_s: 2.0, latency_s: 0.5}
  - {kind: estop, start_s: 50.0, duration_s: 1.5}
  - {kind: reset_edge, start_s: 53.0}
  - {kind: reset_static, start_s: 55.0, duration_s: 5.0}
  - {kind: robot_link_loss, start_s: 56.0, duration_s: 2.0}
  - {kind: reset_edge, start_s: 62.0}
  - {kind: scan_overrun, start_s: 65.0, overrun_s: 0.1}
  - {kind: reset_edge, start_s: 68.0}
