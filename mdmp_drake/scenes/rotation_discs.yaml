# Pure rotation, the paper's Fig. "rot" (b, c), bounding spheres: the problem of rotation_exact.yaml
# (a robot disc of radius 2 cm crossing a band 1 m high near its upper edge, past two upright 0.96 m
# x 0.1 m blocks that only rotate about their centres), with each block replaced by the paper's
# bounding volumes: four discs of radius 0.13 m centred at 0.12 m and 0.36 m either side of the
# pivot along the block, the circumcircles of its four 0.24 m x 0.1 m quarters
# (mdmp_drake.discs.cover_with_discs(block, count=4); radius rounded up by 0.1 mm). Their union
# contains the block, reaches 1 cm closer to the band's edges (a 1 cm gap at both ends) and bulges 8
# cm beyond its long sides. Clearing an end takes about 0.41 rad per block, a little more than the
# rectangle needs. Paper: total rotation 1.01 rad with spheres, 0.98 rad exact.
name: rotation_discs
robot:
  model: dct
  geometry:
    - !Disc {radius: 0.02}
  limits: {lower: [-0.1, -0.05, -0.3], upper: [0.1, 0.05, 0.3]}
  time_step: 0.1
start: [-1.7, 0.4, 0.0]
goal: [1.7, 0.4, 0.0]
workspace: [-2.0, 2.0, -0.5, 0.5]
obstacles:
  - name: block_west
    mode: rotate
    pose: [-0.7, 0.0, 1.5707963267948966]
    geometry:
      - !Disc {radius: 0.1301, offset: [-0.36, 0.0, 0.0]}
      - !Disc {radius: 0.1301, offset: [-0.12, 0.0, 0.0]}
      - !Disc {radius: 0.1301, offset: [0.12, 0.0, 0.0]}
      - !Disc {radius: 0.1301, offset: [0.36, 0.0, 0.0]}
  - name: block_east
    mode: rotate
    pose: [0.7, 0.0, 1.5707963267948966]
    geometry:
      - !Disc {radius: 0.1301, offset: [-0.36, 0.0, 0.0]}
      - !Disc {radius: 0.1301, offset: [-0.12, 0.0, 0.0]}
      - !Disc {radius: 0.1301, offset: [0.12, 0.0, 0.0]}
      - !Disc {radius: 0.1301, offset: [0.36, 0.0, 0.0]}
planner:
  goal_angle_tolerance: 3.141592653589793
