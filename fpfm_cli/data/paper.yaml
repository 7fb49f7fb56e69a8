# The paper's own published values, and the bands our reproduction claims against them.
#
# Source: Elkilany et al., "Potential Field Method Parameters Tuning Using Fuzzy Inference System
# for Adaptive Formation Control of Multi-Mobile Robots", Robotics 2020, 9(1), 10
# (doi:10.3390/robotics9010010). Values are copied as printed; every
# reading we had to make is stated in a comment beside it. Robots R1..R3, runs 1..5, metres.
#
# Accuracy: the paper prints percentages without a formula. Ours is
#   accuracy = 100 * (1 - mean(E) / L),  L = length of the reference path,
# where mean(E) is the robot's mean over the five runs of its Table 1 (or Table 2) average.
# Checked: the five-run means of avg E_t are 0.10458 / 0.08682 / 0.10764 m and of avg E_f
# 0.02590 / 0.02918 / 0.03804 m; with L = 5 m they give 97.91 / 98.26 / 97.85 % and
# 99.48 / 99.42 / 99.24 %, i.e. exactly the printed 97.9 / 98.3 / 97.8 and 99.5 / 99.4 / 99.2 %
# (overall 98.01 % and 99.38 %). All six round correctly for 4.961 m <= L <= 5.007 m only, so
# the paper's numbers are consistent with this definition and L ~ 5 m (the paper never states
# the path length; 5 m is our inference from its percentages).

paper:
  citation: "Elkilany et al., Robotics 2020, 9(1), 10"
  doi: "10.3390/robotics9010010"

# Sections 6 (Discussion) and 7 (Conclusions): one pair of numbers for all experiments
# ("straight lines and sinusoidal trajectories").
# Inconsistent with Section 5.1: 99.8 % formation accuracy would need a mean E_f of 0.010 m with
# L = 5 m, but Table 2's averages give 0.031 m (99.4 %, as Section 5.1 itself says). We quote
# 99.8 % as printed and compare against the Section 5.1 values.
discussion:
  accuracy_t: 98.0
  accuracy_f: 99.8

experiments:
  narrow_passage:
    section: "5.1"
    figures: [7, 8, 9]
    # Not printed in the paper: the length that makes its percentages come out (see above).
    path_length: 5.0
    robots: [R1, R2, R3]

    # Table 1. Statistical data for tracking error E_t, five sequential independent runs.
    # One row per run (Run 1..5), columns R1, R2, R3.
    # The text checks out against it: max E_t 0.6822..0.7043 m, avg E_t 0.0738..0.1272 m.
    table1:
      max_E_t:
        - [0.6837, 0.6958, 0.6836]
        - [0.683, 0.6935, 0.6841]
        - [0.6836, 0.6977, 0.7043]
        - [0.6822, 0.6969, 0.6836]
        - [0.6833, 0.6963, 0.6921]
      avg_E_t:
        - [0.0986, 0.0738, 0.0912]
        - [0.1086, 0.0826, 0.0998]
        - [0.0956, 0.0977, 0.1267]
        - [0.1071, 0.0857, 0.0933]
        - [0.113, 0.0943, 0.1272]

    # Table 2. Statistical data for formation error E_f, five sequential independent runs.
    # - Run 4, R1, min E_f is printed "0.0.038". We read 0.038. The other single-edit reading,
    #   0.0038, is the only one compatible with min <= avg (that run's R1 avg E_f is 0.0274), but
    #   the table is not self-consistent anyway (next point), so min <= avg cannot decide it.
    #   Neither reading changes any accuracy or band: those use avg E_f only.
    # - Run 2, R3 (min 0.0487 > avg 0.0396) and run 3, R1 (min 0.0202 > avg 0.0132): min above
    #   avg is impossible for one series under any E_f definition; printed as is.
    # - R3's max E_f is 0.3999 or 0.4 in all five runs (R1, R2: 0.106..0.161 m), above
    #   max E_f(R1) + max E_f(R2) in every run: no E_f that is a mean, sum or max over a robot's
    #   neighbours can give it; the nearest neighbour's (our default) or an assigned neighbour's
    #   can. We read it as the start configuration (docs/reconstruction.md, "E_f", "Start").
    # - The text's "the maximum E_f value of the maximum is 0.4 m, and the minimum value reaches
    #   0.11 m" matches the table (0.1059 rounds to 0.11), as do "the maximum value of the
    #   minimum E_f is 0.0487 m" and "the average E_f ranges from 0.0132 to 0.0451 m".
    table2:
      min_E_f:
        - [0.0112, 0.0077, 0.025]
        - [0.0132, 0.0212, 0.0487]
        - [0.0202, 0.0233, 0.0302]
        - [0.038, 0.0122, 0.0142]  # R1 printed "0.0.038", see above
        - [0.0105, 0.0038, 0.0097]
      max_E_f:
        - [0.1296, 0.1196, 0.3999]
        - [0.1363, 0.1203, 0.4]
        - [0.153, 0.1426, 0.4]
        - [0.1167, 0.1059, 0.3999]
        - [0.1402, 0.1608, 0.3999]
      avg_E_f:
        - [0.0278, 0.0245, 0.034]
        - [0.0318, 0.0254, 0.0396]
        - [0.0132, 0.0391, 0.0451]
        - [0.0274, 0.0175, 0.0315]
        - [0.0293, 0.0394, 0.04]

    # Section 5.1 text, per robot R1, R2, R3 [%], and "overall ... approximately" [%].
    accuracy:
      accuracy_t: [97.9, 98.3, 97.8]
      accuracy_f: [99.5, 99.4, 99.2]
    overall:
      accuracy_t: 98.0
      accuracy_f: 99.4

    # Bands: claims about OUR simulation of this experiment, written once from the paper and
    # never tuned to pass. Each is checked per robot on our mean over runs of the statistic
    # (accuracy: 100 * (1 - mean over runs of avg E / L)). A band has a centre, either given
    # (`center`) or, when absent, the paper's per-robot value: the five-run mean of its table for
    # E statistics, the Section 5.1 percentage for accuracies. `tolerance` gives
    # [center - tolerance, center + tolerance]; `factor` gives [center / factor, center * factor].
    bands:
      max_E_t:
        # The paper's max E_t is 0.6822..0.7043 m in all 15 robot-runs: it is the initial
        # robot-target offset (~0.7 m; docs/reconstruction.md, "Start"), reached at t = 0, not a
        # tracking excursion. Our experiment starts each robot its five-run mean max E_t from its
        # target, so the claim is that the error never grows beyond the start offset by more
        # than 0.1 m on average (nor shrinks below it, which would mean a different start).
        center: 0.70
        tolerance: 0.10
      avg_E_t:
        # Same order of magnitude, not the same value: the paper's own spread over robots and
        # runs is a factor 1.7 (0.0738..0.1272 m), and its membership functions (Figure 2 is
        # lost), u -> (v, omega) map and real-robot dynamics are replaced by ours.
        factor: 2.5
      avg_E_f:
        # The paper's spread is a factor 3.4 (0.0132..0.0451 m) and it does not define how E_f
        # is attributed to a robot; ours is |d_ij - d*_ij| to its nearest formation neighbour j.
        factor: 3.0
      accuracy_t:
        # The headline tracking accuracy to its printed precision class. With L = 5 m one
        # percentage point is 0.05 m of mean E_t: stricter than the avg_E_t band above the paper
        # (2.5 x 0.105 m would be 94.8 %), which is why both are stated.
        tolerance: 1.0
      accuracy_f:
        # Same 1 point. Honest caveat: 1 point is 0.05 m of mean E_f, more than the paper's E_f
        # itself (~0.03 m), so this band only says "avg E_f below ~0.08 m"; the avg_E_f band is
        # the sharper formation claim.
        tolerance: 1.0

# Values the paper states in the text about its figures (the figures themselves are lost).
figure_values:
  close_obstacles:
    # Section 5.2 on Figure 11: "the distances reduce to reach 0.2 m while the robots pass the
    # two closely placed obstacles". Two Burger bodies touch at 0.21 m, so 0.2 m is contact
    # (or the robots' own position estimates). Reported beside our min pairwise distance.
    min_pair_distance: 0.2
