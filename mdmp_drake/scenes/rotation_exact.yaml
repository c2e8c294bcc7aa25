# Pure rotation, the paper's Fig. "rot" (d), exact shapes: a point-like robot (a disc of radius
# 2 cm, dct model) crosses a band 1 m high (the workspace, y in [-0.5, 0.5]; the paper's magenta
# lines) from left to right, from (-1.7, 0.4) to (1.7, 0.4), near the band's upper edge, so that
# it meets the blocks near their ends rather than at their pivots (a path through a pivot cannot
# be cleared by any rotation). Two blocks (0.96 m x 0.1 m boxes) stand upright across the band at
# x = -0.7 and x = 0.7, free to rotate about their centres but not to translate. Upright, each
# leaves 2 cm at both of its ends, less than the robot's 4 cm diameter, so each must be turned:
# by about 0.41 rad for the robot to slip past one end (a block of half-length 0.48 m and
# half-width 0.05 m turned by a has its highest corner at 0.48 cos a + 0.05 sin a). The overlap
# penalty of the planning phase is measured on the rectangles themselves (the paper's relaxation
# of the bounding spheres); rotation_discs.yaml is the same problem on bounding discs.
# Paper: total rotation 0.98 rad exact, 1.01 rad with spheres (their block sizes are not given).
name: rotation_exact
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
      - !Box {size: [0.96, 0.1]}
  - name: block_east
    mode: rotate
    pose: [0.7, 0.0, 1.5707963267948966]
    geometry:
      - !Box {size: [0.96, 0.1]}
planner:
  goal_angle_tolerance: 3.141592653589793
