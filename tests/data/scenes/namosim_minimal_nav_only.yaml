# Converted from the namosim scenario minimal_nav_only.svg by `mdmp import namosim`:
# 2 walls (convex pieces), 0 movable obstacles, a disc robot of radius 0.074 m, map 1.52 x 1.47 m (namosim's centimetres, y axis flipped).
# namosim (Chroma-CITI/namosim) is Copyright (c) 2025 BROWN David, MIT licence: see mdmp_drake/scenes/namosim/LICENSE.
name: minimal_nav_only
robot:
  model: dct
  geometry:
  - radius: 0.0737511538944783
    offset: [0.0, 0.0, 0.0]
  limits:
    lower: [-0.03687557694723915, -0.018437788473619574, -0.3]
    upper: [0.03687557694723915, 0.018437788473619574, 0.3]
  time_step: 0.1
start: [0.1891510593560105, 1.2674889148635984, 0.0]
goal: [1.2776040728505842, 0.20018892516881606, 0.0]
workspace: [0.0, 1.5186304000000002, 0.0, 1.4725102]
obstacles:
- name: wall_top
  mode: fixed
  pose: [0.0, 0.0, 0.0]
  geometry:
  - !Polygon
    vertices:
    - [1.5185619, 1.4166492000000002]
    - [1.5185619, 1.4725102]
    - [0.0, 1.4725102]
    - [0.0, 1.4166492000000002]
    offset: [0.0, 0.0, 0.0]
  weight: 1.0
- name: wall_bottom
  mode: fixed
  pose: [0.0, 0.0, 0.0]
  geometry:
  - !Polygon
    vertices:
    - [0.9360403400000001, 1.05385715]
    - [1.4574027, 1.05385715]
    - [1.5186303, 1.10951862]
    - [0.9360403400000001, 1.10951862]
    offset: [0.0, 0.0, 0.0]
  - !Polygon
    vertices:
    - [0.5798069499999999, 1.05014639]
    - [0.5796944000000002, 1.111374]
    - [0.0027830740000001695, 1.111374]
    - [0.058444541, 1.05014639]
    offset: [0.0, 0.0, 0.0]
  - !Polygon
    vertices:
    - [1.4574027, 1.05385715]
    - [1.4574027, 0.06493839999999995]
    - [1.5186303, 0.0]
    - [1.5186303, 1.10951862]
    offset: [0.0, 0.0, 0.0]
  - !Polygon
    vertices:
    - [0.058444541, 1.05014639]
    - [0.0027830740000001695, 1.111374]
    - [0.0027830740000001695, 0.0]
    - [0.058444541, 0.06493839999999995]
    offset: [0.0, 0.0, 0.0]
  - !Polygon
    vertices:
    - [1.5186303, 0.0]
    - [1.4574027, 0.06493839999999995]
    - [0.058444541, 0.06493839999999995]
    - [0.0027830740000001695, 0.0]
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
  goal_tolerance: 0.018437788473619574
  goal_angle_tolerance: 3.141592653589793
  solver: snopt
  rounds: 3
  starts: 1
refinement:
  delta: 0.003687557694723915
  samples: 32
  max_increments: 400
  seed: 0
  polish: true
  joint: true
  objective: displacement
  joint_starts: 1
  global_starts: 0
