name: narrow_passage
dt: 0.1
duration: 120.0
robots:
  count: null
  start_behind: 0.7
  jitter:
    xy: 0.002
    theta: 0.01
  starts:
  - pose:
    - -0.3945
    - 0.0
    - 0.0
    jitter: null
  - pose:
    - -0.8403
    - 0.25
    - 0.0
    jitter: null
  - pose:
    - -0.375
    - -0.8998
    - 1.2298
    jitter: null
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
  - type: box
    center:
    - 2.5
    - 0.55
    size:
    - 1.0
    - 0.5
    angle: 0.0
  - type: box
    center:
    - 2.5
    - -0.55
    size:
    - 1.0
    - 0.5
    angle: 0.0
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
  delay: 0.5
  delay_steps: null
  drop: 0.0
controller:
  r_tar: 0.3
  r_obs: 0.25
  k_v: 2.0
  k_omega: 3.0
  epsilon: 0.001
  force_clip: 50.0
  blend: 0.0
  gains:
    k_tar: 0.4500000000000003
    k_obs: 0.10833333333333324
    k_form: 0.10833333333333324
  perception:
    model: per_beam
    jump: 0.15
    neighbour_margin: 0.05
  fis:
    inputs:
      d_tar:
        universe:
        - 0.0
        - 1.0
        sets:
          Target:
            mf: trapmf
            params:
            - 0.0
            - 0.0
            - 0.15
            - 0.3
          Nearby:
            mf: trapmf
            params:
            - 0.15
            - 0.3
            - 0.44999999999999996
            - 0.6
          Remote:
            mf: trapmf
            params:
            - 0.44999999999999996
            - 0.6
            - 1.0
            - 1.0
      d_obs:
        universe:
        - 0.1
        - 0.5
        sets:
          Danger:
            mf: trapmf
            params:
            - 0.1
            - 0.1
            - 0.2
            - 0.3
          Caution:
            mf: trimf
            params:
            - 0.2
            - 0.3
            - 0.4
          Safety:
            mf: trapmf
            params:
            - 0.3
            - 0.4
            - 0.5
            - 0.5
      d_neb1:
        universe:
        - 0.0
        - 1.0
        sets:
          Danger:
            mf: trapmf
            params:
            - 0.0
            - 0.0
            - 0.2
            - 0.4
          Swarm:
            mf: trimf
            params:
            - 0.3
            - 0.5
            - 0.7
          Remote:
            mf: trapmf
            params:
            - 0.6
            - 0.8
            - 1.0
            - 1.0
      d_neb2:
        universe:
        - 0.0
        - 1.0
        sets:
          Danger:
            mf: trapmf
            params:
            - 0.0
            - 0.0
            - 0.2
            - 0.4
          Swarm:
            mf: trimf
            params:
            - 0.3
            - 0.5
            - 0.7
          Remote:
            mf: trapmf
            params:
            - 0.6
            - 0.8
            - 1.0
            - 1.0
    outputs:
      k_tar:
        universe:
        - 0.0
        - 1.0
        sets:
          S:
            mf: trimf
            params:
            - 0.0
            - 0.15
            - 0.3
          M:
            mf: trimf
            params:
            - 0.25
            - 0.45
            - 0.65
          L:
            mf: trimf
            params:
            - 0.5
            - 0.7
            - 0.9
          VL:
            mf: trapmf
            params:
            - 0.8
            - 0.95
            - 1.0
            - 1.0
      k_obs:
        universe:
        - 0.0
        - 1.0
        sets:
          S:
            mf: trapmf
            params:
            - 0.0
            - 0.0
            - 0.1
            - 0.3
          M:
            mf: trimf
            params:
            - 0.25
            - 0.5
            - 0.75
          L:
            mf: trapmf
            params:
            - 0.7
            - 0.9
            - 1.0
            - 1.0
      k_form:
        universe:
        - 0.0
        - 1.0
        sets:
          S:
            mf: trapmf
            params:
            - 0.0
            - 0.0
            - 0.1
            - 0.3
          M:
            mf: trimf
            params:
            - 0.25
            - 0.5
            - 0.75
          L:
            mf: trapmf
            params:
            - 0.7
            - 0.9
            - 1.0
            - 1.0
    rules:
    - if:
        d_tar: Target
      then:
        k_tar: M
      weight: 1.0
    - if:
        d_tar: Nearby
      then:
        k_tar: L
      weight: 1.0
    - if:
        d_tar: Remote
      then:
        k_tar: VL
        k_obs: S
        k_form: S
      weight: 1.0
    - if:
        d_obs: Danger
      then:
        k_tar: S
        k_obs: L
        k_form: S
      weight: 1.0
    - if:
        d_obs: Caution
      then:
        k_obs: M
      weight: 1.0
    - if:
        d_obs: Safety
      then:
        k_obs: S
      weight: 1.0
    - if:
        d_neb1: Danger
      then:
        k_tar: S
        k_obs: S
        k_form: L
      weight: 1.0
    - if:
        d_neb1: Swarm
      then:
        k_form: S
      weight: 1.0
    - if:
        d_neb1: Remote
      then:
        k_form: M
      weight: 1.0
    - if:
        d_neb2: Danger
      then:
        k_tar: S
        k_obs: S
        k_form: L
      weight: 1.0
    - if:
        d_neb2: Swarm
      then:
        k_form: S
      weight: 1.0
    - if:
        d_neb2: Remote
      then:
        k_form: M
      weight: 1.0
    resolution: 1001
metrics:
  stuck_e_t: 0.25
  stuck_speed: 0.02
  stuck_window: 2.0
  omega_deadband: 0.05
  success_tolerance: 0.2
  success_grace: 20.0
  regain_tolerance: 0.05
  gates: []
  formation_error: nearest
