# The smallest instance: a corridor 1.2 m wide (the workspace bounds are its walls) with one disc
# obstacle of radius 0.3 m in its middle, straight between the start and the goal. The gaps on
# either side are 0.3 m, narrower than the 0.4 m robot disc, so the obstacle must be displaced:
# by at least 0.1 m towards a wall, which opens the 0.4 m gap on the other side.
name: one_obstacle
robot:
  model: dct
  geometry:
    - !Disc {radius: 0.2}
  limits: {lower: [-0.1, -0.05, -0.3], upper: [0.1, 0.05, 0.3]}
  time_step: 0.1
start: [-1.5, 0.0, 0.0]
goal: [1.5, 0.0, 0.0]
workspace: [-2.0, 2.0, -0.6, 0.6]
obstacles:
  - name: crate
    mode: translate
    pose: [0.0, 0.0, 0.0]
    geometry:
      - !Disc {radius: 0.3}
