# A box stacked on another in a channel, the lower one overlapping the straight path: the
# channel's walls (fixed, 1 cm either side of the boxes) leave the boxes room only upwards, and
# the upper box sits 2 cm above the lower one. Pushing the lower box 0.054 m up and the upper one
# 0.034 m up clears the path (sum d 0.089). Sample-Displacement instead grows the lower box's
# circle of candidates for ten increments before the upper box joins the sampling, and ends with
# the boxes far apart (sum d 0.63); the polish seeded there stays in that basin (0.62), so the
# polish from other starts is what finds the 0.089.
name: overshoot
robot:
  model: dct
  geometry:
    - !Disc {radius: 0.2}
  limits: {lower: [-0.1, -0.05, -0.3], upper: [0.1, 0.05, 0.3]}
  time_step: 0.1
start: [-1.5, 0.0, 0.0]
goal: [1.5, -0.05, 0.0]
workspace: [-2.0, 2.0, -0.5, 2.0]
obstacles:
  - {name: floor, mode: fixed, pose: [0.0, -0.4, 0.0], geometry: [!Box {size: [4.0, 0.2]}]}
  - {name: left, mode: fixed, pose: [-0.26, 0.9, 0.0], geometry: [!Box {size: [0.2, 1.3]}]}
  - {name: right, mode: fixed, pose: [0.26, 0.9, 0.0], geometry: [!Box {size: [0.2, 1.3]}]}
  - {name: lower, mode: translate, pose: [0.0, 0.2, 0.0], geometry: [!Box {size: [0.3, 0.3]}]}
  - {name: upper, mode: translate, pose: [0.0, 0.52, 0.0], geometry: [!Box {size: [0.3, 0.3]}]}
