# A bar on a swivel caster across a corridor 0.88 m wide: a 1 m x 0.1 m box at its centre,
# tilted 0.3 rad, that may both slide and turn about its centre (mode planar). Turning is cheap
# (rho = 0.2 m of cost per radian, below its 0.5 m circumradius). Level, the bar leaves 0.39 m
# on each side, less than the robot's 0.4 m diameter, so no turn alone clears the way; tilted,
# it needs a long slide (about 0.16 m). The cheapest clearing is the turn to level (0.3 rad,
# cost 0.06) and a slide of about 1 cm.
name: planar_bar
robot:
  model: dct
  geometry:
    - !Disc {radius: 0.2}
  time_step: 0.1
start: [-2.0, 0.0, 0.0]
goal: [2.0, 0.0, 0.0]
workspace: [-2.5, 2.5, -0.44, 0.44]
obstacles:
  - name: bar
    mode: planar
    pose: [0.0, 0.0, 0.3]
    geometry:
      - !Box {size: [1.0, 0.1]}
    rho: 0.2
