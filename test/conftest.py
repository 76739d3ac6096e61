"""
Test-wide set-up: DDS on loopback, the ament index, a private ROS domain.

Standard library only (``pytest test/unit`` runs with numpy alone): ``quatlos_ros.ros``
and its ``loopback`` module import nothing from ROS (Hypothesis is used when installed).
This runs before any test module imports rclpy, so every node the tests create in process,
and every process they spawn (they inherit os.environ), stays on 127.0.0.1.
"""

import os
import random

from quatlos_ros.ros import loopback

# Assigned, not defaulted: a hostile outer value (SUBNET, another peer) is overridden.
# Spelled out here as well as in loopback.LOOPBACK_ENV, so a reader of this file sees it.
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ['ROS_STATIC_PEERS'] = '127.0.0.1'
loopback.apply_loopback(os.environ)
os.environ.setdefault('ROS_PYTHON_CHECK_FIELDS', '1')
# A private domain per test run, so two runs on one machine never hear each other.
os.environ.setdefault('ROS_DOMAIN_ID', str(random.Random(os.getpid()).randint(1, 100)))
loopback.add_ament_prefix(os.environ)


try:
    from hypothesis import settings as _hypothesis_settings
except ImportError:                      # a venv without the test extra: no property tests
    _hypothesis_settings = None
else:
    # No per-example deadline: a property's verdict must not depend on the machine's load
    # (speed is measured by the benchmarks, never asserted in a test).
    _hypothesis_settings.register_profile('quatlos', deadline=None)


def pytest_configure(config):
    """Load the ``quatlos`` Hypothesis profile unless ``--hypothesis-profile`` names one."""
    if _hypothesis_settings is not None and not config.getoption('hypothesis_profile',
                                                                 default=None):
        _hypothesis_settings.load_profile('quatlos')
