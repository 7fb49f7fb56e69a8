# Local-minimum worlds on a sine — paper Section 5.3, Figure 14
# (experiments/local_minimum_sine.yaml at the centre).
#
# The sine's amplitude and wavelength vary around the bundled 0.5 m and 2.5 m; three to five
# posts (radius about the bundled 0.1 m) stand on the path itself, one after another by arc
# length, so the leading robot meets each head-on while the path turns.
name: local_minimum_sine
description: three to five posts on a sinusoidal path, with clutter beside it
base: local_minimum_sine
seed: 2020
margin: 0.05
path:
  amplitude: {uniform: [0.35, 0.65]}
  wavelength: {uniform: [2.0, 3.0]}
posts:
  count: {uniform: [3, 5]}
  at: {uniform: [0.8, 1.4]}
  spacing: {uniform: [1.0, 1.4]}
  radius: {uniform: [0.08, 0.12]}
clutter:
  density: {uniform: [0.0, 0.3]}
  radius: {uniform: [0.05, 0.1]}
  clear: 0.45
  within: 1.1
start:
  spread: {uniform: [0.0, 0.04]}
  turn: {uniform: [0.0, 0.1]}
