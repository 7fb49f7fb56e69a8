name: local_minimum_sine-tuned-fixed
description: A sinusoidal path with four posts on it; the robots escape each local
  minimum
paper:
  section: '5.3'
  figures: '14'
dt: 0.1
runs: 5
seed: 2020
robots:
  count: 3
  start_behind: 0.7
world:
  obstacles:
  - type: circle
    center:
    - 0.9
    - 0.3853
    radius: 0.1
  - type: circle
    center:
    - 1.9
    - -0.499
    radius: 0.1
  - type: circle
    center:
    - 3.1
    - 0.499
    radius: 0.1
  - type: circle
    center:
    - 4.1
    - -0.3853
    radius: 0.1
reference:
  path:
    type: sine
    start:
    - 0
    - 0
    length: 5.0
    amplitude: 0.5
    wavelength: 2.5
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
