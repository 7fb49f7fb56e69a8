# Narrow passage — paper Section 5.1, Figures 7–9, Tables 1–2.
#
# A moving target leads three TurtleBot3 Burgers in a triangle (side r_form = 0.5 m)
# along a straight 5 m line at 0.05 m/s. Halfway, two walls leave a passage 0.60 m wide
# and 1.0 m long. The triangle is 0.5 m wide between centres and 0.71 m wide with
# bodies, so it cannot pass as it is: the outer robots must squeeze towards the centre
# line (a body needs |y| <= 0.195 m to clear the walls) and re-form after the exit.
# r_obs = 0.25 m < gap/2 so that the two walls' pushes do not cancel the target pull at
# the entrance (a gap g blocks both controllers when r_obs >= g/2; docs/reconstruction.md,
# "Passage width and r_obs").
#
# Start poses, reconstructed from Tables 1-2 (docs/reconstruction.md, "Start"): each robot
# starts as far from its t = 0 target as its five-run mean max E_t (R1 0.6832, R2 0.6960,
# R3 0.6895 m), R1 and R2 straight behind their slots (0.511 m apart: each other's nearest
# neighbour, E_f 0.011 m), R3 on the circle of radius 0.6895 m round its slot where its
# nearest neighbour (R1) is r_form + 0.4 = 0.9 m away (Table 2's max E_f of R3, 0.3999-0.4 m
# in every run), facing its target. Section 5.1: the pair distances "are initially very
# large" (0.51, 0.90, 1.24 m). The jitter is small because the paper's R1 max E_t spans only
# 0.6822-0.6837 m over five runs.
name: narrow_passage
description: Three robots in a triangle squeeze through a 0.60 m passage and re-form
paper: {section: "5.1", figures: "7-9", tables: "1-2"}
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
  obstacles:
    - {type: box, center: [2.5, 0.55], size: [1.0, 0.5]}
    - {type: box, center: [2.5, -0.55], size: [1.0, 0.5]}
reference:
  path: {type: line, start: [0, 0], end: [5, 0]}
  speed: 0.05
formation: {shape: triangle, r_form: 0.5}
controller: {kind: fis, r_tar: 0.3, r_obs: 0.25}
