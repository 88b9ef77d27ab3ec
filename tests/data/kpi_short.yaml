# A short workflow for the KPI tests: kits of two parts, a 6 s assembly (by the robot in
# autonomous mode too), the operator at the seed's stations reaching over the table.
name: kpi_short
cell: ../../configs/cell.yaml
seed: 3
cell_overrides:
  - "task.parts=[{name: gear, count: 1}, {name: cover, count: 1}]"
  - "task.assembly=[{name: all_parts, duration_s: 6}]"
workflow:
  units: 1
  assembly_s: 6
  reach_every_s: 3
  reach_s: 1.5
