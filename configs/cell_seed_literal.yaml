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
  restart: automatic          # a zone stop restarts when the field clears (SF_ESPE S_AutoReset)
  start_reset: true           # S_StartReset: the cell comes up running when clear
  discrepancy_s: 0.1          # OSSD pair (SF_Equivalent DiscrepancyTime)
  test_pulse_timeout_s: 0.15  # the OSSDs test themselves every 40 ms; frames come every ~30 ms
  max_frame_age_s: 0.15       # older scanner frames count as an occupied field
  field_set_timeout_s: 0.12
  estop_present: true
  estop_discrepancy_s: 0.2
  robot_link_timeout_s: 0.2
  stop_monitoring_s: 1.0      # SF_SafetyRequest: commanded stop -> robot standstill
  supplement_general_m: 0.1   # ISO 13855 Z: PSENscan tolerance Z_T
  supplement_reflection_m: 0.0  # no reflective surfaces within 3 m of the fields
  robot_position_uncertainty_m: 0.01

camera:
  # The depth-camera device comes with the devices issue (5). A cell whose camera is enabled
  # but delivers no frames runs capped at V_c (a camera that never delivered is stale, DESIGN
  # 4.1), so it stays disabled until the device set produces skeleton frames. The secondary
  # loop's keys are the seed's (warning 1.2 m, stop 0.3 m, cap 0.3).
  enabled: false
  warning_distance_m: 1.2
  stop_distance_m: 0.3
  cap: 0.3
  intrusion_m: 0.1
  measured_human_speed: false
  human_speed_floor_mps: 0.3
  human_speed_mps: 1.6
  stale_action: cap
  max_frame_age_s: 0.15
  min_valid_joints: 8
  position_uncertainty_m: 0.05
  stopping_model: braking

journal:
  path: out/journal.jsonl
