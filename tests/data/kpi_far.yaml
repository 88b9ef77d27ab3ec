# kpi_short with the stations far from the robot: the operator's joints never come within the
# camera's warning distance (1.2 m) of the robot, nor close enough for the ISO/TS 15066 bound
# to cut full speed, but the stations are inside the protective fields (3.0 m).
name: kpi_far
cell: ../../configs/cell.yaml
seed: 3
cell_overrides:
  - "task.parts=[{name: gear, count: 1}, {name: cover, count: 1}]"
  - "task.assembly=[{name: all_parts, duration_s: 6}]"
workflow:
  units: 2
  assembly_s: 8
  reach_every_s: 4
  reach_s: 1.5
  station_x_m: 2.6
  reach_x_m: 2.25
  reach_z_m: 1.0
