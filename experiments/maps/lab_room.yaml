# A drawn lab room as ROS map_server writes a map (map_saver's greys: 254 free, 205 unknown,
# 0 occupied), 180 x 100 cells of 5 cm: x in [-2, 7] m, y in [-2.5, 2.5] m. Walls 0.1 m
# thick round the floor x in [-1.5, 6.5], y in [-2, 2]; a partition 1 m deep (x in [2, 3])
# with a doorway 0.6 m wide at y in [-0.3, 0.3]; a square pillar x in [4, 4.3], y in
# [-1.4, -1.1]; a round pillar of radius 0.15 m at (0.9, 1.3); unknown outside the walls.
# tests/experiment/test_occupancy.py draws the same room and checks this image is it.
image: lab_room.pgm
resolution: 0.05
origin: [-2.0, -2.5, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
mode: trinary
