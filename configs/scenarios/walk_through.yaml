# A person walks in from the far end of the cell along the left quadrant (the robot's
# working quadrant in configs/cell.yaml), through the warning field into the protective
# field, stands there for a few seconds and walks back out.
#   t ~ 5 s   warning field (fraction 0.5, REDUCED)
#   t ~ 7 s   protective field (fraction 0, SAFEGUARD_STOP)
#   t ~ 15.6 s out of the protective field, t ~ 16.8 s out of the warning field
name: walk_through
cell: ../cell.yaml
duration_s: 30
seed: 1
persons:
  - name: operator
    appear_s: 0.0
    waypoints:
      - {x_m: 5.5, y_m: 0.22, dwell_s: 2.0}
      - {x_m: 1.6, y_m: 0.22, speed_mps: 0.5, dwell_s: 4.0}
      - {x_m: 5.5, y_m: 0.22, speed_mps: 0.8}
