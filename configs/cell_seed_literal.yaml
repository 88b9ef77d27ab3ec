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
  max_connections: 8                       # more are refused at once
  allowed_clients: [127.0.0.0/8, "::1/128"] # client addresses (CIDR); add your network to serve it
  idle_timeout_s: 10.0                     # a client with no recipe set up by then is closed
  send_buffer_s: 1.0                       # a client that stops reading is closed at this much unsent data
  max_packages_per_s: 2000                 # a client sending more is read more slowly (TCP backpressure)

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
    protective_field: {depth_m: 1.0}
    warning_field: {depth_m: 1.5}
  - name: scanner_right
    quadrant: right
    mount: {x_m: 0.0, y_m: -0.5, yaw_rad: 0.0}
    height_m: 0.4
    response_time_s: 0.062
    resolution_m: 0.07
    protective_field: {depth_m: 1.0}
    warning_field: {depth_m: 1.5}

safety:
  restart: automatic
  start_reset: true

journal:
  path: out/journal.jsonl
