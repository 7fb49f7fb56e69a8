name: close_obstacles-tuned-fixed
description: The triangle breaks up to pass a 0.30 m gap between two posts, one robot
  at a time
paper:
  section: '5.2'
  figures: 10-11
dt: 0.1
duration: 120
runs: 5
seed: 2020
robots:
  count: 3
  start_behind: 0.7
world:
  obstacles:
  - type: circle
    center:
    - 2.5
    - 0.45
    radius: 0.3
  - type: circle
    center:
    - 2.5
    - -0.45
    radius: 0.3
reference:
  path:
    type: line
    start:
    - 0
    - 0
    end:
    - 5
    - 0
  speed: 0.05
formation:
  shape: triangle
  r_form: 0.5
controller:
  kind: fixed
  r_tar: 0.3
  r_obs: 0.14
  gains:
    k_tar: 0.6141581218456464
    k_obs: 0.016669482030499783
    k_form: 0.2993222459226972
metrics:
  gates:
  - - - 2.5
      - -0.15
    - - 2.5
      - 0.15
