"""The world: geometry, LiDAR, unicycle kinematics, communication, the step loop."""
