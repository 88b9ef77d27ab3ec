# The seed paper's literal layout: safety zones covering about 1.5 m in length and 900 mm in
# width in front of the UR5, split into a left and a right quadrant at the robot base. Kept
# as a finding, not a bug: with the same stopping performance as configs/cell.yaml the
# protective fields end far inside the ISO 13855 minimum distance (`plc-runtime check`
# shows by how much, and docs/safety.md what stopping time would make it pass).
cell:
  name: seed_literal
  mode: proposed

scan:
  period_s: 0.002
  watchdog_s: 0.050
  watchdog_sensitivity: 3

rtde:
  host: 127.0.0.1
  port: 30004
  controller_version: [3, 15, 8, 106339]
  base_rate_hz: 125

robot:
  model: ur5
  reach_m: 0.85
  tool_length_m: 0.15
  base: {x_m: 0.0, y_m: 0.0, z_m: 0.8, yaw_rad: 0.0}
  reaction_time_s: 0.05
  stopping_time_s: 0.35
  working_quadrant: left

speeds:
  full_tcp_mps: 1.0
  normal_fraction: 1.0
  warning_fraction: 0.5
  danger_fraction: 0.0

area:
  near_x_m: 0.0
  length_m: 1.5
  width_m: 0.9
  centre_y_m: 0.0

scanners:
  - name: scanner_left
    quadrant: left
    mount: {x_m: 0.0, y_m: 0.5, yaw_rad: 0.0}
    height_m: 0.4
    response_time_s: 0.062
    resolution_m: 0.07
    opening_angle_deg: 275      # PSEN sc M 5.5
    range_m: 5.5                # protective field range; warning fields up to 40 m
    frame_period_s: 0.030       # one revolution
    multiple_evaluation: 2      # 2 x 30 ms + 2 ms output = the 62 ms response time
    test_pulse_period_s: 0.040  # OSSD self-test pulses while high, channel b 20 ms after a
    switch_over_delay_s: 0.120  # field-set switch-over ("input delay"), 30 ms steps, > 90 ms
    protective_field: {depth_m: 1.0}
    warning_field: {depth_m: 1.5}
  - name: scanner_right
    quadrant: right
    mount: {x_m: 0.0, y_m: -0.5, yaw_rad: 0.0}
    height_m: 0.4
    response_time_s: 0.062
    resolution_m: 0.07
    opening_angle_deg: 275      # PSEN sc M 5.5
    range_m: 5.5                # protective field range; warning fields up to 40 m
    frame_period_s: 0.030       # one revolution
    multiple_evaluation: 2      # 2 x 30 ms + 2 ms output = the 62 ms response time
    test_pulse_period_s: 0.040  # OSSD self-test pulses while high, channel b 20 ms after a
    switch_over_delay_s: 0.120  # field-set switch-over ("input delay"), 30 ms steps, > 90 ms
    protective_field: {depth_m: 1.0}
    warning_field: {depth_m: 1.5}

safety:
  restart: automatic
  start_reset: true

camera:
  # D435i-class depth camera with skeleton tracking, behind and above the robot looking along +x
  mount: {x_m: -0.5, y_m: 0.0, z_m: 2.1, yaw_rad: 0.0, pitch_rad: 0.6}
  rate_hz: 30
  latency_s: 0.05
  horizontal_fov_deg: 87
  vertical_fov_deg: 58
  min_range_m: 0.3
  max_range_m: 6.0
  noise_m: 0.02               # per axis at 2 m, grows with distance squared
  dropout_probability: 0.0

journal:
  path: out/journal.jsonl
