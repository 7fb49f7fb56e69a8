# Two closely placed obstacles — paper Section 5.2, Figures 10–11.
#
# Two round posts (radius 0.3 m) stand across the path at x = 2.5 m with a gap of 0.30 m
# between their surfaces, centred on the path: one TurtleBot3 Burger (0.21 m wide) fits
# through, two side by side (0.42 m) do not. The triangle (side r_form = 0.5 m) has to
# break, the robots pass one behind another and re-form after the posts; a robot that
# drives round the outside of a post does not succeed (metrics.gates: the segment between
# the posts' surfaces must be crossed). The rear slots (0.25 m either side of the path)
# run into the posts' inner halves, so the posts push the rear robots towards the gap.
# r_obs = 0.14 m is below half the gap: on the centre line the posts are out of range,
# and with r_obs >= gap/2 the two posts' repulsions cancel the target pull in front of
# the gap and both controllers stall (docs/reconstruction.md, "Close obstacles").
# The paper's Figure 11 shows pair distances down to 0.2 m; Eq. (3) with the FIS cannot
# hold two robots that close (docs/reconstruction.md): the report gives the minimum.
name: close_obstacles
description: The triangle breaks up to pass a 0.30 m gap between two posts, one robot at a time
paper: {section: "5.2", figures: "10-11"}
dt: 0.1
duration: 120
runs: 5
seed: 2020
robots: {count: 3, start_behind: 0.7}
world:
  obstacles:
    - {type: circle, center: [2.5, 0.45], radius: 0.3}
    - {type: circle, center: [2.5, -0.45], radius: 0.3}
reference:
  path: {type: line, start: [0, 0], end: [5, 0]}
  speed: 0.05
formation: {shape: triangle, r_form: 0.5}
controller: {kind: fis, r_tar: 0.3, r_obs: 0.14}
metrics:
  gates: [[[2.5, -0.15], [2.5, 0.15]]]
