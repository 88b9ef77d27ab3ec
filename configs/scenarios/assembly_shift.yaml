# The seed's stent-gun assembly (Katyara et al., section IV): the operator assembles a unit at
# the station of one quadrant, reaching over the table to the parts the robot has sorted, while
# the robot sorts in the other quadrant; after each unit the operator steps back out of the
# protective fields, the robot takes the quadrant the operator has left, and the operator walks
# to the other station. The shift block is expanded on load (plc_runtime/config/shift.py); make the
# shift longer with `--set shift.units=5`, change the operator with `--set shift.behaviour.kind=antagonistic`.
#   t ~ 4.3 s   the operator reaches the right station (right quadrant: danger; the robot sorts left)
#   every 8 s   a reach over the table: only the camera sees the hand
#   t ~ 44 s    swap: out to x = 3.4 m, the robot goes right, the operator to the left station
#   t ~ 96 s    the operator leaves
name: assembly_shift
cell: ../cell.yaml
seed: 7
shift:
  units: 2
  first_quadrant: right
  assembly_s: 40
  reach_every_s: 8
  reach_s: 2.5
  operator: operator
  height_m: 1.75
  walk_speed_mps: 1.0
  behaviour: {kind: indifferent}
