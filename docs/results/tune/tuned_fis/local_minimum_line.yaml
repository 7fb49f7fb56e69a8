name: local_minimum_line-tuned-fis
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
