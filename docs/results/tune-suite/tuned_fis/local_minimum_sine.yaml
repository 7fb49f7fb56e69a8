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
            - 0.19793770410613332
            - 0.433332597024424
          Nearby:
            mf: trapmf
            params:
            - 0.19793770410613332
            - 0.433332597024424
            - 0.5130354063987468
            - 0.5809001075846771
          Remote:
            mf: trapmf
            params:
            - 0.5130354063987468
            - 0.5809001075846771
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
            - 0.12146193761723371
            - 0.19039803259160362
          Caution:
            mf: trimf
            params:
            - 0.12146193761723371
            - 0.19039803259160362
            - 0.32134782658158817
          Safety:
            mf: trapmf
            params:
            - 0.19039803259160362
            - 0.32134782658158817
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
            - 0.26043301741392255
            - 0.3356389383163264
          Swarm:
            mf: trimf
            params:
            - 0.29312682927716993
            - 0.4546091623838174
            - 0.6957746594521732
          Remote:
            mf: trapmf
            params:
            - 0.5045027579825965
            - 0.7353044541120431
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
            - 0.26043301741392255
            - 0.3356389383163264
          Swarm:
            mf: trimf
            params:
            - 0.29312682927716993
            - 0.4546091623838174
            - 0.6957746594521732
          Remote:
            mf: trapmf
            params:
            - 0.5045027579825965
            - 0.7353044541120431
            - 1.0
            - 1.0
