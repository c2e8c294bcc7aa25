# Converted from the namosim scenario 1_robot_2_obstacles.svg by `mdmp import namosim`:
# 4 walls (convex pieces), 2 movable obstacles, a disc robot of radius 0.603 m, map 15.30 x 13.50 m (namosim's centimetres, y axis flipped).
# namosim (Chroma-CITI/namosim, commit bb857218b5c4) is Copyright (c) 2025 BROWN David, MIT licence: see LICENSE beside this file.
name: 1_robot_2_obstacles
robot:
  model: dct
  geometry:
  - radius: 0.6031879637409198
    offset: [0.0, 0.0, 0.0]
  limits:
    lower: [-0.3015939818704599, -0.15079699093522994, -0.3]
    upper: [0.3015939818704599, 0.15079699093522994, 0.3]
  time_step: 0.1
start: [1.6630718498647625, 11.457751582367582, 0.0]
goal: [13.515028039554016, 1.8963829428145547, 0.0]
workspace: [0.0, 15.3, 0.0, 13.5]
obstacles:
- name: box_1
  mode: translate
  pose: [5.3465579000000005, 6.9365601, 0.0]
  geometry:
  - !Box
    size: [1.6, 1.6]
    offset: [0.0, 0.0, 0.0]
  weight: 1.0
- name: box_2
  mode: translate
  pose: [9.6408839, 6.8784965, 0.0]
  geometry:
  - !Box
    size: [1.6000002, 1.6]
    offset: [0.0, 0.0, 0.0]
  weight: 1.0
- name: wall_1
  mode: fixed
  pose: [0.0, 0.0, 0.0]
  geometry:
  - !Polygon
    vertices:
    - [15.3, 12.997251]
    - [15.3, 13.5]
    - [0.0, 13.5]
    - [0.0, 12.997251]
    offset: [0.0, 0.0, 0.0]
  weight: 1.0
- name: wall_4
  mode: fixed
  pose: [0.0, 0.0, 0.0]
  geometry:
  - !Polygon
    vertices:
    - [15.3, 0.0]
    - [15.3, 0.5027489999999997]
    - [0.0, 0.5027489999999997]
    - [0.0, 0.0]
    offset: [0.0, 0.0, 0.0]
  weight: 1.0
- name: wall_3
  mode: fixed
  pose: [0.0, 0.0, 0.0]
  geometry:
  - !Polygon
    vertices:
    - [10.785399, 0.380097000000001]
    - [10.785399, 5.4735341]
    - [4.3378955999999995, 5.4735341]
    - [4.3378955999999995, 0.380097000000001]
    offset: [0.0, 0.0, 0.0]
  weight: 1.0
- name: wall_2
  mode: fixed
  pose: [0.0, 0.0, 0.0]
  geometry:
  - !Polygon
    vertices:
    - [10.692707, 8.6594868]
    - [10.692707, 13.00152561]
    - [4.319284, 13.00152561]
    - [4.319284, 8.6594868]
    offset: [0.0, 0.0, 0.0]
  weight: 1.0
weights:
  M_u: [1.0, 1.0, 1.0]
  M_x: [1.0, 1.0, 0.0]
  M_i: 100.0
  M_g: [100.0, 100.0, 1.0]
  huber_delta: 0.5
planner:
  horizon: 21
  max_steps: 600
  goal_tolerance: 0.15079699093522994
  goal_angle_tolerance: 3.141592653589793
  solver: snopt
refinement:
  delta: 0.030159398187045987
  samples: 32
  max_increments: 400
  seed: 0
  polish: true
  joint: true
