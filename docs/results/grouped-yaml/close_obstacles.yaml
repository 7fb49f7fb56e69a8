name: close_obstacles
description: The triangle breaks up to pass a 0.30 m gap between two posts, one robot
  at a time
paper:
  section: '5.2'
  figures: 10-11
dt: 0.1
duration: 120.0
runs: 5
seed: 2020
robots:
  count: 3
  start_behind: 0.7
  jitter:
    xy: 0.02
    theta: 0.05
  starts: null
robot:
  saturation: wheels
  v_max: 0.22
  omega_max: 2.84
  radius: 0.105
  wheel_separation: 0.16
  contact: true
world:
  bounds: null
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
lidar:
  beams: 360
  range_min: 0.12
  range_max: 3.5
  noise: gaussian
  sigma: 0.01
  rate: 5.0
reference:
  path:
    type: line
    start:
    - 0.0
    - 0.0
    end:
    - 5.0
    - 0.0
  speed: 0.05
formation:
  shape: triangle
  r_form: 0.5
  offsets: null
  count: null
  neighbours: formation
comms:
  delay: 0.0
  delay_steps: null
  drop: 0.0
controller:
  kind: fis
  r_tar: 0.3
  r_obs: 0.14
  k_v: 2.0
  k_omega: 3.0
  epsilon: 0.001
  force_clip: 50.0
  blend: 0.0
  gains: fis_free_space
  perception:
    model: grouped
    jump: 0.15
    neighbour_margin: 0.05
  fis: null
metrics:
  stuck_e_t: 0.25
  stuck_speed: 0.02
  stuck_window: 2.0
  omega_deadband: 0.05
  success_tolerance: 0.2
  success_grace: 20.0
  regain_tolerance: 0.05
  gates:
  - - - 2.5
      - -0.15
    - - 2.5
      - 0.15
  formation_error: nearest
