# An "extended intrusion" (the seed's term): a person stands beside the table, outside the
# monitored corridor (|y| > 0.45 m, so in no scanner field), and reaches over the table towards
# the robot sorting in the left quadrant. The scanners see nothing; the camera sees the hand
# within a few centimetres of the robot's path, and only the secondary loop can slow the robot.
#   t ~ 2.4 s  the person stands at the table, beside the corridor
#   t = 4-7 s  the reach (hand at (0.5, 0.5, 0.95) m)
#   t ~ 10 s   gone again
name: intrusion_reach
cell: ../cell.yaml
duration_s: 12
seed: 3
persons:
  - name: visitor
    height_m: 1.75
    start: {x_m: 3.0, y_m: 0.85}
    timeline:
      - walk: {x_m: 0.9, y_m: 0.8, speed_mps: 0.9}
      - stand: {duration_s: 1.5}
      - reach: {to: {x_m: 0.5, y_m: 0.5, z_m: 0.95}, duration_s: 3.0}
      - stand: {duration_s: 1.0}
      - leave: {x_m: 3.0, y_m: 0.85, speed_mps: 0.9}
