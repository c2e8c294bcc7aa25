# field: obstacles[0].geometry[0]
# defect: the tag written without its '!', Disc {radius: 0.25} (a key 'Disc {radius')
name: base
robot:
  model: dct
  geometry:
    - !Disc {radius: 0.2}
  limits: {lower: [-0.1, -0.05, -0.3], upper: [0.1, 0.05, 0.3]}
  time_step: 0.1
start: [-1.5, 0.0, 0.0]
goal: [1.5, 0.0, 0.0]
workspace: [-2.0, 2.0, -1.0, 1.0]
obstacles:
  - name: crate
    mode: translate
    pose: [0.0, 0.5, 0.0]
    geometry:
      - Disc {radius: 0.25}
    weight: 1.0
  - name: table
    mode: rotate
    pose: [0.0, -0.5, 0.3]
    geometry:
      - !Box {size: [0.6, 0.3], offset: [0.05, 0.0, 0.1]}
  - name: wedge
    mode: translate
    pose: [0.8, 0.0, 0.0]
    geometry:
      - !Polygon {vertices: [[0.0, 0.0], [0.3, 0.0], [0.0, 0.3]]}
  - name: pillar
    mode: fixed
    pose: [-0.8, -0.6, 0.0]
    geometry:
      - !Box {size: [0.2, 0.2]}
