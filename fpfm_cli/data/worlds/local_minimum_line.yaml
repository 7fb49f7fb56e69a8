# Local-minimum worlds on a line — paper Section 5.3, Figure 13
# (experiments/local_minimum_line.yaml at the centre).
#
# One to three round posts stand on (or near) the formation's centre line, so the leading
# robot's target passes through them: the target pull and a post's push are opposed. Post
# radius stays below 0.145 m so that only the leading robot's slot track is blocked (the rear
# slots run 0.25 m either side: 0.25 - 0.105 = 0.145 m), as in the bundled world; the count,
# spacing and offsets vary around its single 0.1 m post at x = 2.5 m.
name: local_minimum_line
description: one to three posts on a straight path's centre line, with clutter beside it
base: local_minimum_line
seed: 2020
margin: 0.05
posts:
  count: {uniform: [1, 3]}
  at: {uniform: [1.4, 2.6]}
  spacing: {uniform: [0.9, 1.4]}
  radius: {uniform: [0.07, 0.14]}
  offset: {normal: [0.0, 0.03], bounds: [-0.06, 0.06]}
clutter:
  density: {uniform: [0.0, 0.4]}
  radius: {uniform: [0.05, 0.12]}
  clear: 0.45
  within: 1.2
start:
  spread: {uniform: [0.0, 0.04]}
  turn: {uniform: [0.0, 0.1]}
  behind: {uniform: [0.5, 0.9]}
