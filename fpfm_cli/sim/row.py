"""The columns of one trace row the simulator writes for every robot, whatever its controller
(README, "Output layout"): the state first (with odometry, the pose estimate after it), the
controller's declared diagnostics between, the world's clearance and contact flag last. Kept
apart from the step loop so that readers of traces need no kernel."""

STATE_COLUMNS = ("t", "robot", "x", "y", "theta", "v", "omega", "target_x", "target_y")
WORLD_COLUMNS = ("clearance", "collided")
ESTIMATE_COLUMNS = ("x_hat", "y_hat", "theta_hat")  # the odometry's pose, when it is on
