"""
Baseline of the lockstep benchmark: the simulator's side of the exchange, no simulation.

It does what ``simulator_node`` does in lockstep with ``publish_clock``, minus the vehicle:
publish ``/clock`` then ``odom`` stamped t_k, wait for the ``desired_attitude`` stamped
exactly t_k, advance t by one odometry period (0.1 s), publish again; before the first
answer it republishes every second (a free-running steady timer, like the
simulator's answer timer, which is never restarted: a restart wakes the executor once
more per cycle). Same QoS as the simulator (reliable, volatile,
depth 10 on all three topics), one pre-built Odometry whose stamp alone changes. Paired
with ``echo_node.py --clock`` it is a bare rclpy ping-pong pair doing the demo's
exchange. The parameter ``paused`` (bool) halts the exchange and, set back to false,
resumes it at once (through the parameter services every rclpy node has, so no entity
is added)::

    python bench/pinger_node.py [--no-clock] --ros-args -r __ns:=/bare
"""

import sys
from typing import List, Optional

import echo_node
from geometry_msgs.msg import QuaternionStamped
from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMsg

from quatlos_ros.ros import names  # noqa: I100 (the package after the ROS imports)
from quatlos_ros.ros import parameters

#: Simulation time per cycle, ns: the simulator's default odometry period (10 Hz).
STEP_NS = 100_000_000
#: Republish period before the first answer, s (the simulator's lockstep_timeout).
HOLD_S = 1.0


class PingerNode(Node):
    """Publish /clock + odom stamped t, advance t on the answer stamped t."""

    def __init__(self, clock: bool = True) -> None:
        """Create the publishers, the answer subscription and the hold timer; publish t=0."""
        super().__init__('bench_pinger')
        qos = parameters.qos_default()
        self._odom_pub = self.create_publisher(Odometry, names.ODOM, qos)
        self._clock_pub = self.create_publisher(ClockMsg, names.CLOCK, qos) if clock else None
        self.create_subscription(QuaternionStamped, names.DESIRED_ATTITUDE, self._on_answer,
                                 qos)
        self.create_timer(HOLD_S, self._on_hold_timer,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        self._answered = False
        self._t_ns = 0
        self._odom = Odometry()
        self._odom.header.frame_id = names.WORLD_FRAME
        self._odom.child_frame_id = names.BODY_FRAME
        self._odom.pose.pose.orientation.w = 1.0
        self._clock_msg = ClockMsg()
        self._paused = bool(self.declare_parameter('paused', False).value)
        self.add_post_set_parameters_callback(self._on_parameters)
        self._publish()

    def _on_parameters(self, params) -> None:
        for param in params:
            if param.name == 'paused':
                self._paused = bool(param.value)
                if not self._paused:
                    self._publish()

    def _on_answer(self, msg: QuaternionStamped) -> None:
        stamp = msg.header.stamp
        if self._paused or stamp.sec * 1_000_000_000 + stamp.nanosec != self._t_ns:
            return
        self._answered = True
        self._t_ns += STEP_NS
        self._publish()

    def _on_hold_timer(self) -> None:
        if not self._answered:
            self._publish()
        self._answered = False

    def _publish(self) -> None:
        if self._paused:
            return
        stamp = self._odom.header.stamp
        stamp.sec, stamp.nanosec = divmod(self._t_ns, 1_000_000_000)
        if self._clock_pub is not None:
            self._clock_msg.clock = stamp
            self._clock_pub.publish(self._clock_msg)
        self._odom_pub.publish(self._odom)


def main(args: Optional[List[str]] = None) -> int:
    """Spin the pinger until SIGINT / SIGTERM."""
    return echo_node.spin_baseline(lambda flags: PingerNode(clock='--no-clock' not in flags),
                                   args)


if __name__ == '__main__':
    sys.exit(main())
