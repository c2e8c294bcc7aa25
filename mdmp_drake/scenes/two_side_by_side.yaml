# Two bins side by side across a corridor 1.62 m wide: discs of radius 0.3 m at y = -0.32 and
# y = 0.32, 4 cm apart, each 0.19 m from its wall. The robot (a disc of radius 0.2 m) fits through
# none of the three gaps. Passing between the bins costs 0.36 m of displacement (each pushed 0.18 m
# towards its wall); squeezing along a wall costs more (0.38 m: one bin 0.21 m, and it pushes the
# other 0.17 m). So the cheapest solution pushes both bins apart.
name: two_side_by_side
robot:
  model: dct
  geometry:
    - !Disc {radius: 0.2}
  limits: {lower: [-0.1, -0.05, -0.3], upper: [0.1, 0.05, 0.3]}
  time_step: 0.1
start: [-1.5, 0.0, 0.0]
goal: [1.5, 0.0, 0.0]
workspace: [-2.0, 2.0, -0.81, 0.81]
obstacles:
  - name: bin_south
    mode: translate
    pose: [0.0, -0.32, 0.0]
    geometry:
      - !Disc {radius: 0.3}
  - name: bin_north
    mode: translate
    pose: [0.0, 0.32, 0.0]
    geometry:
      - !Disc {radius: 0.3}
