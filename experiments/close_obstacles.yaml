# Two closely placed obstacles — paper Section 5.2, Figures 10–11.
#
# Two round posts (radius 0.15 m) stand across the path at x = 2.5 m, centres 0.75 m
# apart, leaving a 0.45 m gap on the path. A TurtleBot3 Burger is 0.21 m wide, so one
# robot fits through the gap at a time: the triangle (side r_form = 0.5 m) has to break,
# the robots pass one behind another (pairwise distances drop well below r_form, the
# paper's Figure 11 shows about 0.2 m) and re-form after the posts. r_obs = 0.2 m is
# below half the gap: with r_obs >= gap/2 the two posts' repulsions cancel the target
# pull at the gap and both controllers stall (DESIGN.md §6). That is a limit of Eq. (2)
# that the FIS does not lift, and the sweep over r_obs in `fpfm sweep` shows it.
name: close_obstacles
description: The triangle breaks up to pass a 0.45 m gap between two posts, one robot at a time
paper: {section: "5.2", figures: "10-11"}
dt: 0.1
duration: 120
runs: 5
seed: 2020
robots: {count: 3, start_behind: 0.7}
world:
  obstacles:
    - {type: circle, center: [2.5, 0.375], radius: 0.15}
    - {type: circle, center: [2.5, -0.375], radius: 0.15}
reference:
  path: {type: line, start: [0, 0], end: [5, 0]}
  speed: 0.05
formation: {shape: triangle, r_form: 0.5}
controller: {kind: fis, r_tar: 0.3, r_obs: 0.2}
