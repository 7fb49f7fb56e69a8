name: local_minimum_sine-tuned-fis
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
  kind: fis
  r_tar: 0.3
  r_obs: 0.3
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
            - 0.12852780955333792
            - 0.3559001796993943
          Nearby:
            mf: trapmf
            params:
            - 0.12852780955333792
            - 0.3559001796993943
            - 0.5602407256115104
            - 0.6075003244687113
          Remote:
            mf: trapmf
            params:
            - 0.5602407256115104
            - 0.6075003244687113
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
            - 0.12849598313089805
            - 0.15595232859251154
          Caution:
            mf: trimf
            params:
            - 0.12849598313089805
            - 0.15595232859251154
            - 0.2317609831293112
          Safety:
            mf: trapmf
            params:
            - 0.15595232859251154
            - 0.2317609831293112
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
            - 0.24201812039909015
            - 0.4336428430407512
          Swarm:
            mf: trimf
            params:
            - 0.3023045101531855
            - 0.6236575251297517
            - 0.8623017098135591
          Remote:
            mf: trapmf
            params:
            - 0.6440604734415577
            - 0.9259450404707155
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
            - 0.24201812039909015
            - 0.4336428430407512
          Swarm:
            mf: trimf
            params:
            - 0.3023045101531855
            - 0.6236575251297517
            - 0.8623017098135591
          Remote:
            mf: trapmf
            params:
            - 0.6440604734415577
            - 0.9259450404707155
            - 1.0
            - 1.0
