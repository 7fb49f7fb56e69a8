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
