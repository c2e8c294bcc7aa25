# The IAS domain with the dct robot, a solution that moves fewer obstacles (paper Fig. C (a)).
# The room, robot and 35 obstacles of ias.yaml (a disc robot of radius 0.2 m with the paper's
# down-range / cross-range / turn dynamics crossing 7 m x 3 m of clutter from (-3, 0) to (3, 0)),
# with a low overlap weight M_i = 10: the planning phase runs nearly straight and overlaps few
# obstacles, but deeply, so the solution moves fewer obstacles and displaces them more in total
# than ias_dct_less.yaml, which weighs the overlaps 100 times more. The pair shows that minimum
# displacement does not imply the minimum number of obstacles moved. Paper: 7 obstacles, sum y
# 1.19 -> sum d 1.32 (their layout is not published and sparser than ours, where every crossing
# pushes about two obstacles per column of the clutter).
name: ias_dct_few
robot:
  model: dct
  geometry:
    - !Disc {radius: 0.2}
  limits: {lower: [-0.1, -0.05, -0.3], upper: [0.1, 0.05, 0.3]}
  time_step: 0.1
start: [-3.0, 0.0, 0.0]
goal: [3.0, 0.0, 0.0]
workspace: [-3.5, 3.5, -1.5, 1.5]
weights:
  M_u: [1.0, 1.0, 1.0]
  M_x: [1.0, 1.0, 0.0]
  M_i: 10.0
  M_g: [100.0, 100.0, 1.0]
  huber_delta: 0.5
obstacles:
  - {name: bin1, mode: translate, pose: [-2.131, -1.166, 0.0], geometry: [!Disc {radius: 0.28}]}
  - name: crate1
    mode: translate
    pose: [-2.358, -0.635, -1.894]
    geometry:
      - !Polygon {vertices: [[0.257, 0.02], [0.068, 0.249], [-0.121, 0.228], [-0.248, -0.07], [-0.129, -0.223], [0.119, -0.229]]}
  - name: chair1
    mode: translate
    pose: [-2.221, 0.036, 2.821]
    geometry:
      - !Box {size: [0.35, 0.35]}
  - {name: bin2, mode: translate, pose: [-2.334, 0.633, 0.0], geometry: [!Disc {radius: 0.31}]}
  - {name: bin3, mode: translate, pose: [-2.36, 1.205, 0.0], geometry: [!Disc {radius: 0.16}]}
  - {name: bin4, mode: translate, pose: [-1.517, -1.1, 0.0], geometry: [!Disc {radius: 0.2}]}
  - name: table1
    mode: translate
    pose: [-1.562, -0.51, -1.722]
    geometry:
      - !Box {size: [0.51, 0.33]}
  - {name: bin5, mode: translate, pose: [-1.479, 0.05, 0.0], geometry: [!Disc {radius: 0.26}]}
  - {name: bin6, mode: translate, pose: [-1.551, 0.633, 0.0], geometry: [!Disc {radius: 0.28}]}
  - {name: bin7, mode: translate, pose: [-1.554, 1.268, 0.0], geometry: [!Disc {radius: 0.18}]}
  - {name: bin8, mode: translate, pose: [-0.856, -1.141, 0.0], geometry: [!Disc {radius: 0.25}]}
  - {name: bin9, mode: translate, pose: [-0.636, -0.494, 0.0], geometry: [!Disc {radius: 0.2}]}
  - name: chair2
    mode: translate
    pose: [-0.663, 0.119, 0.067]
    geometry:
      - !Box {size: [0.33, 0.33]}
  - {name: bin10, mode: translate, pose: [-0.675, 0.693, 0.0], geometry: [!Disc {radius: 0.34}]}
  - {name: bin11, mode: translate, pose: [-0.76, 1.274, 0.0], geometry: [!Disc {radius: 0.17}]}
  - {name: bin12, mode: translate, pose: [-0.076, -1.129, 0.0], geometry: [!Disc {radius: 0.25}]}
  - name: crate2
    mode: translate
    pose: [0.075, -0.572, 0.975]
    geometry:
      - !Polygon {vertices: [[0.282, -0.075], [-0.193, 0.218], [-0.163, -0.241]]}
  - {name: bin13, mode: translate, pose: [-0.042, 0.075, 0.0], geometry: [!Disc {radius: 0.25}]}
  - {name: bin14, mode: translate, pose: [-0.006, 0.659, 0.0], geometry: [!Disc {radius: 0.21}]}
  - {name: bin15, mode: translate, pose: [0.064, 1.224, 0.0], geometry: [!Disc {radius: 0.23}]}
  - {name: bin16, mode: translate, pose: [0.765, -1.287, 0.0], geometry: [!Disc {radius: 0.17}]}
  - {name: bin17, mode: translate, pose: [0.797, -0.706, 0.0], geometry: [!Disc {radius: 0.28}]}
  - name: crate3
    mode: translate
    pose: [0.717, -0.106, 2.788]
    geometry:
      - !Polygon {vertices: [[0.251, 0.009], [0.042, 0.248], [-0.251, -0.009], [-0.072, -0.241]]}
  - {name: bin18, mode: translate, pose: [0.801, 0.541, 0.0], geometry: [!Disc {radius: 0.27}]}
  - {name: bin19, mode: translate, pose: [0.648, 1.084, 0.0], geometry: [!Disc {radius: 0.23}]}
  - {name: bin20, mode: translate, pose: [1.602, -1.143, 0.0], geometry: [!Disc {radius: 0.29}]}
  - {name: bin21, mode: translate, pose: [1.462, -0.533, 0.0], geometry: [!Disc {radius: 0.27}]}
  - name: table2
    mode: translate
    pose: [1.494, 0.069, -2.685]
    geometry:
      - !Box {size: [0.5, 0.36]}
  - {name: bin22, mode: translate, pose: [1.426, 0.755, 0.0], geometry: [!Disc {radius: 0.24}]}
  - {name: bin23, mode: translate, pose: [1.475, 1.263, 0.0], geometry: [!Disc {radius: 0.17}]}
  - name: table3
    mode: translate
    pose: [2.257, -1.258, -0.085]
    geometry:
      - !Box {size: [0.55, 0.33]}
  - {name: bin24, mode: translate, pose: [2.167, -0.674, 0.0], geometry: [!Disc {radius: 0.29}]}
  - name: chair3
    mode: translate
    pose: [2.219, -0.09, 0.398]
    geometry:
      - !Box {size: [0.39, 0.39]}
  - {name: bin25, mode: translate, pose: [2.276, 0.464, 0.0], geometry: [!Disc {radius: 0.25}]}
  - name: chair4
    mode: translate
    pose: [2.326, 1.067, -2.67]
    geometry:
      - !Box {size: [0.36, 0.36]}
