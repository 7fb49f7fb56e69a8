name: close_obstacles-tuned-fis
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
  kind: fis
  r_tar: 0.3
  r_obs: 0.14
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
        - 0.07
        - 0.5
        sets:
          Danger:
            mf: trapmf
            params:
            - 0.07
            - 0.07
            - 0.07997359409581432
            - 0.08958331500737905
          Caution:
            mf: trimf
            params:
            - 0.07997359409581432
            - 0.08958331500737905
            - 0.11611634409525894
          Safety:
            mf: trapmf
            params:
            - 0.08958331500737905
            - 0.11611634409525894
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
metrics:
  gates:
  - - - 2.5
      - -0.15
    - - 2.5
      - 0.15
