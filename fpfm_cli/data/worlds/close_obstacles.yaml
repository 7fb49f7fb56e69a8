# Close-obstacle worlds — paper Section 5.2 (experiments/close_obstacles.yaml at the centre).
#
# Two round posts across the straight path with a gap between their surfaces that one
# TurtleBot3 Burger (0.21 m) fits through and two side by side do not; the gap is the
# world's gate (metrics.gates): a robot that drives round the outside does not succeed. Post
# radius, gap, position and offset vary around the bundled 0.3 m posts with a 0.30 m gap at
# x = 2.5 m. r_obs = 0.14 m (the base's): a gap below 2 r_obs = 0.28 m stalls both
# controllers (docs/reconstruction.md, "Close obstacles").
name: close_obstacles
description: two posts with a one-robot gap across a straight path, with clutter beside it
base: close_obstacles
seed: 2020
margin: 0.05
pair:
  at: {uniform: [2.2, 2.8]}
  radius: {uniform: [0.2, 0.4]}
  gap: {uniform: [0.26, 0.40]}
  offset: {uniform: [-0.05, 0.05]}
clutter:
  density: {uniform: [0.0, 0.4]}
  radius: {uniform: [0.05, 0.12]}
  clear: 0.45
  within: 1.2
start:
  spread: {uniform: [0.0, 0.04]}
  turn: {uniform: [0.0, 0.1]}
  behind: {uniform: [0.5, 0.9]}
