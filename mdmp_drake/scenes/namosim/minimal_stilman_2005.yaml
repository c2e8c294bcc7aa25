# Converted from the namosim scenario minimal_stilman_2005.svg by `mdmp import namosim`:
# 2 walls (convex pieces), 1 movable obstacles, a disc robot of radius 0.074 m, map 1.52 x 1.47 m (namosim's centimetres, y axis flipped).
# namosim (Chroma-CITI/namosim, commit bb857218b5c4) is Copyright (c) 2025 BROWN David, MIT licence: see LICENSE beside this file.
name: minimal_stilman_2005
robot:
  model: dct
  geometry:
  - radius: 0.07375115391909677
    offset: [0.0, 0.0, 0.0]
  limits:
    lower: [-0.036875576959548385, -0.018437788479774193, -0.3]
    upper: [0.036875576959548385, 0.018437788479774193, 0.3]
  time_step: 0.1
start: [0.16754114052147678, 1.191882757968409, 0.0]
goal: [1.275850843474895, 0.20907698903870883, 0.0]
workspace: [0.0, 1.5186302, 0.0, 1.4725102]
obstacles:
- name: movable_box
  mode: translate
  pose: [0.55467998, 1.1892118100000002, 0.0]
  geometry:
  - !Box
    size: [0.1511811, 0.1511811]
    offset: [0.0, 0.0, 0.0]
  weight: 1.0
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
    - [0.93604034, 0.8786725100000001]
    - [1.4574027, 0.8786725100000001]
    - [1.5186303, 0.9250812700000001]
    - [0.93604034, 0.9250812700000001]
    offset: [0.0, 0.0, 0.0]
  - !Polygon
    vertices:
    - [0.5798069499999999, 0.8755786000000001]
    - [0.5796943999999999, 0.92662823]
    - [0.002783074, 0.92662823]
    - [0.058444541, 0.8755786000000001]
    offset: [0.0, 0.0, 0.0]
  - !Polygon
    vertices:
    - [1.4574027, 0.8786725100000001]
    - [1.4574027, 0.05414350000000012]
    - [1.5186303, 0.0]
    - [1.5186303, 0.9250812700000001]
    offset: [0.0, 0.0, 0.0]
  - !Polygon
    vertices:
    - [0.058444541, 0.8755786000000001]
    - [0.002783074, 0.92662823]
    - [0.002783074, 0.0]
    - [0.058444541, 0.05414350000000012]
    offset: [0.0, 0.0, 0.0]
  - !Polygon
    vertices:
    - [1.5186303, 0.0]
    - [1.4574027, 0.05414350000000012]
    - [0.058444541, 0.05414350000000012]
    - [0.002783074, 0.0]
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
  goal_tolerance: 0.018437788479774193
  goal_angle_tolerance: 3.141592653589793
  solver: snopt
refinement:
  delta: 0.0036875576959548386
  samples: 32
  max_increments: 400
  seed: 0
  polish: true
  joint: true
