# Narrow-passage worlds — paper Section 5.1 (experiments/narrow_passage.yaml at the centre).
#
# Two walls across the straight 5 m path leave a passage; its width, length, position and
# offset from the path vary around the bundled 0.60 m x 1.0 m passage at x = 2.5 m. Below
# about 2 r_obs = 0.50 m the two walls' pushes cancel the target pull (docs/reconstruction.md,
# "Passage width and r_obs"): the lower end of the width is where both controllers block.
# Clutter posts stand beside the path, at least 0.4 m from it (clear of the rear slots'
# bodies: 0.25 + 0.105 m), and the start jitter varies.
name: narrow_passage
description: a passage between two walls across a straight path, with clutter beside it
base: narrow_passage
seed: 2020
margin: 0.05
passage:
  at: {uniform: [2.2, 2.8]}
  width: {uniform: [0.45, 0.80]}
  length: {uniform: [0.6, 1.6]}
  offset: {uniform: [-0.08, 0.08]}
  wall: 0.5
clutter:
  density: {uniform: [0.0, 0.5]}
  radius: {uniform: [0.05, 0.12]}
  clear: 0.4
  within: 1.2
start:
  spread: {uniform: [0.0, 0.03]}
  turn: {uniform: [0.0, 0.1]}
