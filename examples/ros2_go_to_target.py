"""A ROS 2 controller of your own, evaluated in fpfm's worlds (docs/ros.md, "Your own ROS 2
controller"): each robot drives to a goal point with a proportional law.

Plain rclpy, nothing of fpfm: it subscribes ``/tb3_i/odom`` and publishes ``/tb3_i/cmd_vel``,
one command per odometry message (so that ``fpfm ros2 sim --lockstep``, which waits for every
robot's command before it steps, advances at once). The goal is given in each robot's odom
frame, which ``fpfm ros2 sim`` places at the robot's nominal start pose: ``--ahead 1.5`` is
1.5 m straight ahead of where the experiment starts the robot.

    fpfm ros2 sim narrow_passage --lockstep --label goto     # one terminal
    python examples/ros2_go_to_target.py --robots 3          # another
    fpfm report reports/narrow_passage-goto

Ctrl-C (or SIGTERM) stops the robots: zero velocity is published before the node goes.
"""

from __future__ import annotations

import argparse
import math
import signal

import rclpy
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions

V_MAX, OMEGA_MAX = 0.22, 2.84  # TurtleBot3 Burger [m/s, rad/s]
K_V, K_OMEGA = 0.5, 2.0  # proportional gains [1/s]
REACHED = 0.05  # [m] a robot this close to its goal stops


def command(x: float, y: float, theta: float, goal: tuple[float, float]) -> tuple[float, float]:
    """(v, omega) towards ``goal`` from pose (x, y, theta), zero once within REACHED."""
    dx, dy = goal[0] - x, goal[1] - y
    distance = math.hypot(dx, dy)
    if distance < REACHED:
        return 0.0, 0.0
    error = (math.atan2(dy, dx) - theta + math.pi) % (2 * math.pi) - math.pi
    v = min(K_V * distance, V_MAX) * max(math.cos(error), 0.0)
    return v, max(-OMEGA_MAX, min(OMEGA_MAX, K_OMEGA * error))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", type=int, default=3, help="robots tb3_0 … tb3_{n-1}")
    parser.add_argument("--ahead", type=float, default=1.5, help="goal ahead of the start [m]")
    args = parser.parse_args()

    # rclpy's own SIGINT handler would shut the context down before the zero command goes out
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    signal.signal(signal.SIGTERM, signal.default_int_handler)  # SIGTERM as Ctrl-C
    node = rclpy.create_node("go_to_target")
    reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    publishers = []
    for i in range(args.robots):
        pub = node.create_publisher(Twist, f"/tb3_{i}/cmd_vel", reliable)
        publishers.append(pub)

        def on_odom(msg: Odometry, pub=pub) -> None:
            p, q = msg.pose.pose.position, msg.pose.pose.orientation
            v, omega = command(p.x, p.y, 2.0 * math.atan2(q.z, q.w), (args.ahead, 0.0))
            out = Twist()
            out.linear.x, out.angular.z = v, omega
            pub.publish(out)

        node.create_subscription(Odometry, f"/tb3_{i}/odom", on_odom, reliable)
    try:
        while True:  # short waits: rclpy.spin would block a signal until the next message
            rclpy.spin_once(node, timeout_sec=0.1)
    except KeyboardInterrupt:
        pass
    finally:
        for pub in publishers:
            pub.publish(Twist())  # zero velocity
        end = node.get_clock().now().nanoseconds + 300_000_000
        while node.get_clock().now().nanoseconds < end:  # let the zero commands go out
            rclpy.spin_once(node, timeout_sec=0.05)
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
