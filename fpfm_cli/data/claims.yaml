# The claims `fpfm compare` decides and the practical equivalence margin δ of each measure:
# a paired difference smaller than δ does not matter for the claim (docs/statistics.md).
# Read once and checked by fpfm_cli.analysis.compare.load_claims: every measure of
# analysis.compare.ALL has a margin > 0 and a reason, every claim names known measures.
margins:
  success:
    margin: 0.05
    reason: "one robot-run in 20 runs of 3 robots is 0.017 of a run's robots; 0.05 is three"
  collision:
    margin: 0.05
    reason: "one run in 20 with a contact"
  stall:
    margin: 0.05
    reason: "one run in 20 with a stall"
  stuck_time:
    margin: 1.0
    reason: "ten steps of 0.1 s; mean stuck times are 2-12 s per run"
  longest_stuck:
    margin: 1.0
    reason: "ten steps of 0.1 s, a fifth of the 5 s that makes a stall"
  omega_reversals_per_s:
    margin: 0.25
    reason: "typical values 2.5-3.6 /s: under a tenth of them"
  dheading_near_obstacles:
    margin: 0.01
    reason: "typical values 0.19-0.24 rad per step: about a twentieth of them"
  reversals_near_per_m:
    margin: 3.0
    reason: "typical values 36-75 /m (5 FIS runs of each paper scenario): under a tenth of them"
  turning_near_per_m:
    margin: 3.0
    reason: "typical values 27-74 rad/m (5 FIS runs of each paper scenario): about a tenth"
  avg_E_t:
    margin: 0.01
    reason: "1 cm; E_t averages 0.1-0.2 m"
  avg_E_f:
    margin: 0.01
    reason: "1 cm, as for avg E_t"
  min_clearance:
    margin: 0.01
    reason: "1 cm; the close obstacles leave 0.045 m a side for a robot in their 0.30 m gap"
  min_robot_distance:
    margin: 0.01
    reason: "1 cm, as for the clearance to an obstacle"
claims:  # experiment -> the claim (the FIS lets the robots ...) and its deciding measures
  narrow_passage:
    text: "pass a narrow passage without oscillating"
    # oscillation near the walls per metre travelled there: Eq. (3)'s chatter in free space
    # does not count, and a robot stalled at the walls is not calm (docs/statistics.md)
    measures: [success, stuck_time, longest_stuck, reversals_near_per_m, turning_near_per_m]
  close_obstacles:
    text: "pass between two closely placed obstacles"
    measures: [success, stuck_time, longest_stuck, collision]
  local_minimum_line:
    text: "escape local minima"
    measures: [success, stuck_time, longest_stuck]
  local_minimum_sine:
    text: "escape local minima"
    measures: [success, stuck_time, longest_stuck]
generic:  # any other experiment
  text: "reach the end of the path without stalling, oscillating or colliding"
  measures: [success, stuck_time, longest_stuck, omega_reversals_per_s, collision]
