"""
Baseline node for the ROS benchmarks: Odometry in, QuaternionStamped out, no work.

It has the guidance node's odometry subscription QoS (best effort, depth 10) and
desired_attitude publisher QoS (reliable, volatile, depth 10), taken from
:mod:`quatlos_ros.ros.parameters`, copies the stamp and frame of every odometry message
into a pre-built QuaternionStamped and publishes it: what is left of the guidance node
when the guidance is taken out. With ``--clock`` it also subscribes to ``/clock`` with the
QoS of rclpy's ``use_sim_time`` clock subscription (best effort, depth 1) and keeps the
latest time: the guidance side of the bare lockstep pair (``pinger_node.py``). Run it like
the real nodes::

    python bench/echo_node.py [--bare | --interface] [--clock] \
        --ros-args -r __ns:=/echo
"""

import os
import sys
from typing import Callable, List, Optional

from geometry_msgs.msg import QuaternionStamped
from nav_msgs.msg import Odometry
import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock as ClockMsg

from quatlos_ros.ros import loopback  # noqa: I100 (the package after the ROS imports)
from quatlos_ros.ros import names
from quatlos_ros.ros import parameters

ODOM_QOS = parameters.qos_odom()
OUT_QOS = parameters.qos_default()
#: rclpy's TimeSource subscribes to /clock with this QoS when use_sim_time is set.
CLOCK_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)


class EchoNode(Node):
    """Answer every ``odom`` with a ``desired_attitude`` carrying its stamp and frame."""

    def __init__(self, bare: bool = False, interface: bool = False,
                 clock: bool = False) -> None:
        """
        Create the subscription and the publisher (the guidance node's QoS).

        ``bare``: no parameter services and no rosout (the fewest executor entities
        rclpy allows). ``interface``: also every other entity the guidance node has
        (waypoints subscription, reset and enable services, its 10 Hz timer, the other
        publishers), all idle: what the node's interface alone costs the executor.
        ``clock``: a ``/clock`` subscription keeping the latest time.
        """
        super().__init__('bench_echo', start_parameter_services=not bare,
                         enable_rosout=not bare)
        self._out = QuaternionStamped()
        self._out.quaternion.w = 1.0
        self._pub = self.create_publisher(QuaternionStamped, names.DESIRED_ATTITUDE, OUT_QOS)
        self.create_subscription(Odometry, names.ODOM, self._on_odom, ODOM_QOS)
        self.clock_time = None
        if clock:
            self.create_subscription(ClockMsg, names.CLOCK, self._on_clock, CLOCK_QOS)
        if interface:
            from diagnostic_msgs.msg import DiagnosticArray
            from geometry_msgs.msg import PointStamped, Vector3Stamped
            from nav_msgs.msg import Path
            from rclpy.clock import Clock, ClockType
            from std_srvs.srv import SetBool, Trigger
            from visualization_msgs.msg import MarkerArray
            for msg_type, topic in ((Vector3Stamped, names.TRACK_ERRORS),
                                    (PointStamped, names.LOS_POINT),
                                    (MarkerArray, names.MARKERS),
                                    (DiagnosticArray, names.DIAGNOSTICS)):
                self.create_publisher(msg_type, topic, OUT_QOS)
            self.create_subscription(Path, names.WAYPOINTS, lambda msg: None,
                                     parameters.qos_waypoints())
            self.create_service(Trigger, names.RESET, lambda req, res: res)
            self.create_service(SetBool, names.ENABLE, lambda req, res: res)
            # The guidance node's one timer: the stale check, 10 Hz on the steady clock.
            self.create_timer(0.1, lambda: None, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def _on_clock(self, msg: ClockMsg) -> None:
        self.clock_time = msg.clock

    def _on_odom(self, msg: Odometry) -> None:
        out = self._out
        out.header.stamp = msg.header.stamp
        out.header.frame_id = msg.header.frame_id
        self._pub.publish(out)


def spin_baseline(make_node: Callable[[List[str]], Node],
                  args: Optional[List[str]] = None) -> int:
    """
    Spin ``make_node(flags)`` until SIGINT / SIGTERM; refuse to start off loopback.

    The baseline nodes' process (this one and ``pinger_node.py``): rclpy's
    SingleThreadedExecutor, what the package's nodes spin.
    """
    for key, value in loopback.LOOPBACK_ENV.items():
        if os.environ.get(key) != value:
            print(f'refusing to start: {key} must be {value!r} (DDS on loopback)',
                  file=sys.stderr)
            return 2
    rclpy.init(args=args)
    node = None
    try:
        node = make_node(sys.argv[1:])
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


def main(args: Optional[List[str]] = None) -> int:
    """Spin the echo node until SIGINT / SIGTERM."""
    return spin_baseline(lambda flags: EchoNode(
        bare='--bare' in flags, interface='--interface' in flags, clock='--clock' in flags),
        args)


if __name__ == '__main__':
    sys.exit(main())
