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
            - 0.05973840107758968
            - 0.22041431404060963
          Nearby:
            mf: trapmf
            params:
            - 0.05973840107758968
            - 0.22041431404060963
            - 0.3710859218150584
            - 0.5882355513301929
          Remote:
            mf: trapmf
            params:
            - 0.3710859218150584
            - 0.5882355513301929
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
            - 0.1484925791888791
            - 0.27472942785340715
          Caution:
            mf: trimf
            params:
            - 0.1484925791888791
            - 0.27472942785340715
            - 0.41038887527879625
          Safety:
            mf: trapmf
            params:
            - 0.27472942785340715
            - 0.41038887527879625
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
            - 0.20458395421478123
            - 0.43467160099742563
          Swarm:
            mf: trimf
            params:
            - 0.2770204681267227
            - 0.5052077400069169
            - 0.6911189528383063
          Remote:
            mf: trapmf
            params:
            - 0.6534806505491753
            - 0.8801979926801398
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
            - 0.20458395421478123
            - 0.43467160099742563
          Swarm:
            mf: trimf
            params:
            - 0.2770204681267227
            - 0.5052077400069169
            - 0.6911189528383063
          Remote:
            mf: trapmf
            params:
            - 0.6534806505491753
            - 0.8801979926801398
            - 1.0
            - 1.0
