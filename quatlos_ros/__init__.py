"""
quatlos_ros: quaternion Line-of-Sight guidance for AUVs (Lekkas & Fossen, 2013).

The core modules (``quaternion``, ``los``, ``path``, ``guidance``, ``vehicle``,
``autopilot``, ``simulation``) need only numpy; the node modules need rclpy.
"""

__version__ = '0.1.0'
