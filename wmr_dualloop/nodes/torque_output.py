"""The wheel torques a node drives the robot with, as the graph's robots take them.

``output: joint_state``: ``wheel_torques`` (JointState, names ``joints``, effort N m,
stamped with the odometry answered); ``output: effort_array``: ``effort_commands``
(Float64MultiArray in ``effort_joints`` order, what a ros2_control effort group controller's
``commands`` topic takes). The force controller and the identification drive publish
through it, so the drive moves a robot exactly as the controller will.
"""

from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from . import advertise, set_stamp


class TorqueOutput:
    """``publish(ns, torques)`` with ``torques = [tau_l, tau_r]`` in ``joints`` order;
    ``settings``: a :class:`~..core.node_settings.TorqueOutputConfig`."""

    def __init__(self, node, settings):
        self.array = settings.output == 'effort_array'
        if self.array:
            self.message = Float64MultiArray()
            self.publisher = advertise(node, 'effort_commands')
            self._order = [settings.joints.index(n) for n in settings.effort_joints]
        else:
            self.message = JointState()
            self.message.name = list(settings.joints)
            self.publisher = advertise(node, 'wheel_torques')

    def set(self, ns, torques):
        """Put ``torques`` answering the odometry stamped ``ns`` into the message."""
        torques = [float(torques[0]), float(torques[1])]
        if self.array:
            self.message.data = [torques[i] for i in self._order]
        else:
            set_stamp(self.message.header.stamp, ns)
            self.message.effort = torques

    def publish(self, ns=None, torques=None):
        """Publish the message (after :meth:`set` with ``ns`` and ``torques`` if given)."""
        if torques is not None:
            self.set(ns, torques)
        self.publisher.publish(self.message)
