name: narrow_passage-tuned-fixed
description: Three robots in a triangle squeeze through a 0.60 m passage and re-form
paper:
  section: '5.1'
  figures: 7-9
  tables: 1-2
dt: 0.1
duration: 120
runs: 5
seed: 2020
robots:
  starts:
  - pose:
    - -0.3945
    - 0.0
    - 0.0
  - pose:
    - -0.8403
    - 0.25
    - 0.0
  - pose:
    - -0.375
    - -0.8998
    - 1.2298
  jitter:
    xy: 0.002
    theta: 0.01
world:
  obstacles:
  - type: box
    center:
    - 2.5
    - 0.55
    size:
    - 1.0
    - 0.5
  - type: box
    center:
    - 2.5
    - -0.55
    size:
    - 1.0
    - 0.5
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
  r_obs: 0.25
  gains:
    k_tar: 0.6141581218456464
    k_obs: 0.016669482030499783
    k_form: 0.2993222459226972
