# Escaping a local minimum on a straight line — paper Section 5.3, Figure 13.
#
# One post (radius 0.1 m, as in the sine experiment) stands on the path of the formation's
# centre of gravity at x = 2.5 m. The triangle's leading robot has its slot on the centre
# line, so its moving target passes straight through the post: the target pull and the
# post's push are collinear and opposed — the classic local minimum of the potential-field
# method. The two rear slots run 0.25 m either side of the line: their bodies clear the
# post by 0.25 - 0.1 - 0.105 = 0.045 m, so only the leading robot's path is blocked (a
# 0.15 m post would block the rear paths too: 0.25 < 0.255). The paper's claim: the leading
# robot goes around the post and returns to its slot, while the two rear robots are only
# "slightly affected" (they still see the post within r_obs; docs/reconstruction.md,
# "Local minimum on a line").
name: local_minimum_line
description: One post on the formation's centre line; the front robot must go around it and return
paper: {section: "5.3", figures: "13"}
dt: 0.1
duration: 120
runs: 5
seed: 2020
robots: {count: 3, start_behind: 0.7}
world:
  obstacles:
    - {type: circle, center: [2.5, 0.0], radius: 0.1}
reference:
  path: {type: line, start: [0, 0], end: [5, 0]}
  speed: 0.05
formation: {shape: triangle, r_form: 0.5}
controller: {kind: fis, r_tar: 0.3, r_obs: 0.3}
