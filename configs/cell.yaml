# The seed cell (Katyara et al.): a UR5 (CB3) on a table, two safety laser scanners with the
# scan plane 0.4 m above the floor, and a monitored corridor 0.9 m wide in front of the robot,
# split at the centre line of the robot base into a left and a right quadrant.
#
# Cell frame: origin on the floor below the robot base, x from the robot towards the person,
# y to the robot's left, z up. Lengths in m, times in s.
#
# Field sizing (ISO 13855, parallel approach; `plc-runtime check` shows every term):
#   T = 0.062 scanner + 2 x 0.002 scan + 0.008 RTDE + 0.05 robot reaction + 0.35 robot stop = 0.474 s
#   S = 1600 mm/s x T + C (1200 - 0.4 x 400 = 1040 mm) + Z (100 mm) = 1898 mm beyond the hazard
#   zone's boundary, which lies 0.85 m reach + 0.15 m tool = 1.0 m from the base: 2.90 m.
#   The protective fields reach 3.0 m: `plc-runtime check` PASS by 102 mm (the seed's own MSD
#   rule, with the robot's 10 mm position uncertainty added: 92 mm). docs/safety.md has the details.
cell:
  name: seed_cell
  mode: proposed

scan:
  period_s: 0.002
  watchdog_s: 0.050
  watchdog_sensitivity: 3

rtde:
  host: 127.0.0.1
  port: 30004
  controller_version: [3, 15, 8, 106339]   # CB3, PolyScope 3.15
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
    protective_field: {depth_m: 3.0}
    warning_field: {depth_m: 4.0}
  - name: scanner_right
    quadrant: right
    mount: {x_m: 0.0, y_m: -0.5, yaw_rad: 0.0}
    height_m: 0.4
    response_time_s: 0.062
    resolution_m: 0.07
    protective_field: {depth_m: 3.0}
    warning_field: {depth_m: 4.0}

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
