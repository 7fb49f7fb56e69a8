name: narrow_passage-tuned-fis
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
  kind: fis
  r_tar: 0.3
  r_obs: 0.25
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
            - 0.12137198734817355
            - 0.14196424644438366
          Caution:
            mf: trimf
            params:
            - 0.12137198734817355
            - 0.14196424644438366
            - 0.1988207373469834
          Safety:
            mf: trapmf
            params:
            - 0.14196424644438366
            - 0.1988207373469834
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
