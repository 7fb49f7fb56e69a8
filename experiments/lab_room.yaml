# Your own map: the narrow-passage formation (paper Section 5.1) through a drawn lab room.
#
# world.map loads a ROS map_server map (maps/lab_room.yaml and its PGM image, paths
# relative to this file) as obstacles: every cell that is not free (occupied, and unknown
# too) is one of the map's rectangles of cells, which the LiDAR sees and the bodies touch
# like any polygon. The room's partition leaves a doorway 0.60 m wide and 1.0 m deep where
# narrow_passage.yaml has its two boxes (x in [2, 3]); the robots start as there and the
# triangle must squeeze through the doorway and re-form in the room beyond, past a square
# pillar. docs/worlds-map.md describes the map file and how it is read.
name: lab_room
description: The narrow-passage triangle through the doorway of a drawn lab room (a ROS map)
dt: 0.1
duration: 120
runs: 5
seed: 2020
robots:
  starts:
    - {pose: [-0.3945, 0.0, 0.0]}
    - {pose: [-0.8403, 0.25, 0.0]}
    - {pose: [-0.3750, -0.8998, 1.2298]}
  jitter: {xy: 0.002, theta: 0.01}
world:
  map: maps/lab_room.yaml
reference:
  path: {type: line, start: [0, 0], end: [5, 0]}
  speed: 0.05
formation: {shape: triangle, r_form: 0.5}
controller: {kind: fis, r_tar: 0.3, r_obs: 0.25}
