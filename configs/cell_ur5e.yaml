# The seed cell with a UR5e (e-Series, RTDE at 500 Hz) in place of the CB3 UR5: two safety
# laser scanners with the scan plane 0.4 m above the floor, and a monitored corridor 0.9 m wide in front of the robot,
# split at the centre line of the robot base into a left and a right quadrant.
#
# Cell frame: origin on the floor below the robot base, x from the robot towards the person,
# y to the robot's left, z up. Lengths in m, times in s.
#
# Field sizing (ISO 13855, parallel approach; `plc-runtime check` shows every term):
#   T = 0.062 scanner + 2 x 0.002 scan + 0.002 RTDE + 0.05 robot reaction + 0.35 robot stop = 0.468 s
#   S = 1600 mm/s x T + C (1200 - 0.4 x 400 = 1040 mm) + Z (100 mm) = 1889 mm beyond the hazard
#   zone's boundary, which lies 0.85 m reach + 0.15 m tool = 1.0 m from the base: 2.89 m.
#   The protective fields reach 3.0 m.
cell:
  name: seed_cell_ur5e
  mode: proposed

scan:
  period_s: 0.002
  watchdog_s: 0.050
  watchdog_sensitivity: 3

rtde:
  host: 127.0.0.1
  port: 30004
  controller_version: [5, 15, 0, 0]        # e-Series, PolyScope 5.15
  base_rate_hz: 500

robot:
  model: ur5e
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
  length_m: 4.5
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
    protective_field: {depth_m: 3.0}
    warning_field: {depth_m: 4.0}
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
    protective_field: {depth_m: 3.0}
    warning_field: {depth_m: 4.0}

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
