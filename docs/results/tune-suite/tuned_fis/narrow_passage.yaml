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
