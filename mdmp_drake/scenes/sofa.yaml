# The sofa domain of the paper's Fig. "world": a living room of 6 m x 4 m (the workspace bounds are
# its walls) that the robot (a disc of radius 0.2 m, dct model) crosses from the start on the
# left (green in the figures) to the goal on the right (red) by pushing sofas around.
# Two rows of sofas, turned to run across the room at x = -1 m and x = 1 m, split it into three
# parts. Each row is a three-seat sofa (2.0 m x 0.85 m) and a two-seat sofa (1.4 m x 0.85 m)
# with a gap of 0.3 m between them and 0.15 m gaps to the walls, all narrower than the robot's
# 0.4 m, so there is no collision-free path. The cheapest way through a row pushes the two sofas
# beside the middle gap apart by 0.1 m in total (or one of them by 0.1 m), so the minimum
# displacement solution moves four sofas, as in the paper. The middle gaps (y = 0.3 m in the west
# row, y = -0.3 m in the east row) lie on the straight line from the start (-2.4, 0.7) to the goal
# (2.4, -0.7). Two armchairs (0.8 m x 0.8 m) and a coffee table (0.9 m x 0.5 m) stand out of the
# way. Every piece translates, with weight 1.
name: sofa
robot:
  model: dct
  geometry:
    - !Disc {radius: 0.2}
  limits: {lower: [-0.1, -0.05, -0.3], upper: [0.1, 0.05, 0.3]}
  time_step: 0.1
start: [-2.4, 0.7, 0.0]
goal: [2.4, -0.7, 0.0]
workspace: [-3.0, 3.0, -2.0, 2.0]
obstacles:
  - name: sofa_west_3seat
    mode: translate
    pose: [-1.0, -0.85, 1.5707963267948966]
    geometry:
      - !Box {size: [2.0, 0.85]}
  - name: sofa_west_2seat
    mode: translate
    pose: [-1.0, 1.15, 1.5707963267948966]
    geometry:
      - !Box {size: [1.4, 0.85]}
  - name: sofa_east_2seat
    mode: translate
    pose: [1.0, -1.15, 1.5707963267948966]
    geometry:
      - !Box {size: [1.4, 0.85]}
  - name: sofa_east_3seat
    mode: translate
    pose: [1.0, 0.85, 1.5707963267948966]
    geometry:
      - !Box {size: [2.0, 0.85]}
  - name: armchair_west
    mode: translate
    pose: [-2.4, -1.4, 0.0]
    geometry:
      - !Box {size: [0.8, 0.8]}
  - name: armchair_east
    mode: translate
    pose: [2.4, 1.4, 0.0]
    geometry:
      - !Box {size: [0.8, 0.8]}
  - name: coffee_table
    mode: translate
    pose: [0.0, -1.5, 0.0]
    geometry:
      - !Box {size: [0.9, 0.5]}
