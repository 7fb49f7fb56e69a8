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
