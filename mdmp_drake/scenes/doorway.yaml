# Two rooms joined by a doorway: a fixed wall across the middle of a 6 m x 3 m workspace (two fixed
# boxes, 0.2 m thick) leaves a doorway 0.8 m wide between y = -0.4 and y = 0.4. A movable cabinet
# (a 0.3 m x 0.7 m box) stands in the doorway, leaving 5 cm on each side, so the robot (a disc of
# radius 0.2 m) can only reach the goal in the other room by pushing the cabinet out of the way,
# through the doorway into either room.
name: doorway
robot:
  model: dct
  geometry:
    - !Disc {radius: 0.2}
  limits: {lower: [-0.1, -0.05, -0.3], upper: [0.1, 0.05, 0.3]}
  time_step: 0.1
start: [-2.5, 0.0, 0.0]
goal: [2.5, 0.0, 0.0]
workspace: [-3.0, 3.0, -1.5, 1.5]
obstacles:
  - name: wall_south
    mode: fixed
    pose: [0.0, -0.95, 0.0]
    geometry:
      - !Box {size: [0.2, 1.1]}
  - name: wall_north
    mode: fixed
    pose: [0.0, 0.95, 0.0]
    geometry:
      - !Box {size: [0.2, 1.1]}
  - name: cabinet
    mode: translate
    pose: [0.0, 0.0, 0.0]
    geometry:
      - !Box {size: [0.3, 0.7]}
