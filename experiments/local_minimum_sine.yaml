# Escaping local minima on a sinusoidal path — paper Section 5.3, Figure 14.
#
# The reference follows y = 0.5 sin(2 pi x / 2.5) over 5 m. Four posts (radius 0.1 m)
# stand on the path itself at x = 0.9, 1.9, 3.1 and 4.1 m, so the formation's leading
# robot meets a post head-on (target pull and post push opposed) four times while the
# path is turning: the paper reports three local minima escaped. The robots must avoid
# every post and return to their slots.
name: local_minimum_sine
description: A sinusoidal path with four posts on it; the robots escape each local minimum
paper: {section: "5.3", figures: "14"}
dt: 0.1
runs: 5
seed: 2020
robots: {count: 3, start_behind: 0.7}
world:
  obstacles:
    - {type: circle, center: [0.9, 0.3853], radius: 0.1}
    - {type: circle, center: [1.9, -0.4990], radius: 0.1}
    - {type: circle, center: [3.1, 0.4990], radius: 0.1}
    - {type: circle, center: [4.1, -0.3853], radius: 0.1}
reference:
  path: {type: sine, start: [0, 0], length: 5.0, amplitude: 0.5, wavelength: 2.5}
  speed: 0.05
formation: {shape: triangle, r_form: 0.5}
controller: {kind: fis, r_tar: 0.3, r_obs: 0.3}
