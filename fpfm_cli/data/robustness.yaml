# The reconstruction's free choices that `fpfm robustness` varies (docs/robustness.md).
#
# Each choice is one entry: its name, why it is free and why these alternatives, and `vary`:
# `--vary` arguments (PATH=VALUES, as `fpfm sweep --vary` spells them, one value per
# alternative). Several arguments are zipped: alternative k sets every path to its k-th value
# (so they need as many values each). `by_experiment` replaces `vary` for the experiments it
# names (settings that differ per scenario, such as r_obs). `labels` names the alternatives
# (default: the values). An alternative equal to the experiment's own setting is its default
# universe and is left out. Every alternative, alone and jointly with any others, must give
# an experiment that validates (tests/studies/test_robustness.py checks the bundled ones).
choices:
  - name: r_form
    reason: >-
      The triangle's side is fpfm's choice (Section 5 gives none); the FIS's neighbour sets
      are derived from it. ±20 %.
    vary:
      - formation.r_form=0.4,0.6
  - name: r_tar
    reason: >-
      r^T of Eq. (1) has no value in the paper; the FIS's d_tar sets are derived from it.
      0.2 and 0.4 m around 0.3 m.
    vary:
      - controller.r_tar=0.2,0.4
  - name: speed
    reason: >-
      The reference speed is fpfm's (5 m in 100 s); the paper gives neither the speed nor
      the duration. Faster only: at 0.04 m/s the 120 s runs end before the path.
    vary:
      - reference.speed=0.075,0.1
  - name: k_v/k_ω
    reason: >-
      The unicycle tracking gains of u → (v, ω) are fpfm's (the paper's robots follow Eq. (4)'s
      direction by a controller it does not give); both halved and both doubled.
    vary:
      - controller.k_v=1,4
      - controller.k_omega=1.5,6
    labels: [halved, doubled]
  - name: dt
    reason: >-
      The control period is fpfm's (10 Hz); 20 Hz, and 5 Hz (one step per LDS-01 scan).
    vary:
      - dt=0.05,0.2
  - name: r_obs
    reason: >-
      r^O of Eq. (2) is set per experiment below half the gap it must pass (a gap g blocks
      both controllers when r_obs >= g/2, docs/reconstruction.md "Passage width and r_obs");
      about ±20 % within that bound.
    vary:
      - controller.r_obs=0.24,0.36
    by_experiment:
      narrow_passage:
        - controller.r_obs=0.2,0.28
      close_obstacles:
        - controller.r_obs=0.11,0.145
  - name: d_obs sets
    reason: >-
      The paper's membership figures are lost; d_obs's sets sit in thirds of the paper's
      0.1-0.5 m universe by default (paper_universe, where the obstacle rules fire), and
      scaled places them by r_obs, where Danger is never reached (docs/reconstruction.md,
      "Where d_obs falls").
    vary:
      - controller.fis.d_obs_sets=scaled
  - name: perception
    reason: >-
      Eq. (4) sums over "the maximum number of obstacles ... 360": every LiDAR reading is one
      obstacle by default; grouped takes the nearest point of each contiguous beam group.
    vary:
      - controller.perception.model=grouped
  - name: baseline gains
    reason: >-
      The paper has no baseline. The fixed gains default to the FIS's own output in free
      space; fpfm tune's constant (0.614 / 0.017 / 0.299, docs/results/tune/tune.md) is the
      best fixed-gain PFM it found over the four scenarios.
    vary:
      - controller.gains.k_tar=0.614
      - controller.gains.k_obs=0.017
      - controller.gains.k_form=0.299
    labels: [tuned]
  - name: odometry
    reason: >-
      The paper's robots know their pose from wheel odometry; the default is the simulated
      pose. With odometry (TurtleBot3 encoders and gyro, seeded drift) the controller and the
      broadcasts use each robot's estimate; the errors are still measured from the true pose
      (metrics.pose: estimate measures them as the paper's robots did).
    vary:
      - odometry=true
    labels: [wheel odometry]
  - name: comms delay
    reason: >-
      The paper's robots broadcast positions over WLAN and it names delays as a limit, but
      gives none; the default has none. 0.2 and 0.4 s (whole steps at every dt above).
    vary:
      - comms.delay=0.2,0.4

# The measure each experiment's specification-curve figure sorts by (a key of compare's
# measures; the table gives every measure that decides the claim). `default`: any other
# experiment.
figure_measure:
  narrow_passage: stuck_time
  close_obstacles: success
  local_minimum_line: stuck_time
  local_minimum_sine: stuck_time
  default: stuck_time
