name: stent_gun_kpi
cell: ../cell.yaml
seed: 7
workflow:
  units: 3
  assembly_s: 40
  assembly_cv: 0.1
  reach_every_s: 8
  reach_s: 2.5
