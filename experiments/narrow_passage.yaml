# Narrow passage — paper Section 5.1, Figures 7–9, Tables 1–2.
#
# A moving target leads three TurtleBot3 Burgers in a triangle (side r_form = 0.5 m)
# along a straight 5 m line at 0.05 m/s. Halfway, two walls leave a passage 0.60 m wide
# and 1.0 m long. The triangle is 0.5 m wide between centres and 0.71 m wide with
# bodies, so it cannot pass as it is: the outer robots must squeeze towards the centre
# line (a body needs |y| <= 0.195 m to clear the walls) and re-form after the exit.
# The robots start 0.7 m behind their slots: the paper's max E_t of 0.68–0.70 m in
# every run is that initial offset. r_obs = 0.25 m < gap/2 so that the two walls' pushes
# do not cancel the target pull at the entrance (a gap g blocks both controllers when
# r_obs >= g/2, see DESIGN.md §6).
name: narrow_passage
description: Three robots in a triangle squeeze through a 0.60 m passage and re-form
paper: {section: "5.1", figures: "7-9", tables: "1-2"}
dt: 0.1
duration: 120
runs: 5
seed: 2020
robots: {count: 3, start_behind: 0.7, jitter: {xy: 0.02, theta: 0.05}}
world:
  obstacles:
    - {type: box, center: [2.5, 0.55], size: [1.0, 0.5]}
    - {type: box, center: [2.5, -0.55], size: [1.0, 0.5]}
reference:
  path: {type: line, start: [0, 0], end: [5, 0]}
  speed: 0.05
formation: {shape: triangle, r_form: 0.5}
controller: {kind: fis, r_tar: 0.3, r_obs: 0.25}
