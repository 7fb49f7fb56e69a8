name: local_minimum_line-tuned-fixed
description: One post on the formation's centre line; the front robot must go around
  it and return
paper:
  section: '5.3'
  figures: '13'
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
    - 0.0
    radius: 0.1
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
  r_obs: 0.3
  gains:
    k_tar: 0.6141581218456464
    k_obs: 0.016669482030499783
    k_form: 0.2993222459226972
