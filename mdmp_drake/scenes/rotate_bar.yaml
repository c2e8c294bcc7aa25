# A turnstile: a corridor 1 m wide with a bar (a 0.9 m x 0.1 m box) across it, free to rotate about
# its centre but not to translate. Upright (rotated 90 degrees) the bar leaves 5 cm at each end,
# less than the 0.1 m diameter of the point-like robot (a disc of radius 5 cm). The bar must be
# turned by about 0.6 rad for the robot to slip past one end.
name: rotate_bar
robot:
  model: dct
  geometry:
    - !Disc {radius: 0.05}
  limits: {lower: [-0.1, -0.05, -0.3], upper: [0.1, 0.05, 0.3]}
  time_step: 0.1
start: [-1.5, 0.0, 0.0]
goal: [1.5, 0.0, 0.0]
workspace: [-2.0, 2.0, -0.5, 0.5]
obstacles:
  - name: bar
    mode: rotate
    pose: [0.0, 0.0, 1.5707963267948966]
    geometry:
      - !Box {size: [0.9, 0.1]}
