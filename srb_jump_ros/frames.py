"""The robot's frame tree and description on ROS: /tf, /tf_static and /robot_description.

What robot_state_publisher and an odometry source would publish, from sim_node (neither
exists in the wheels):

- /robot_description (std_msgs/String, reliable, transient_local, depth 1): the URDF;
- /tf_static (tf2_msgs/TFMessage, transient_local): the URDF's fixed joints, and
  `base_link` -> the URDF's root link when the root has another name;
- /tf: `odom` -> `base_link` (the simulated floating base), `odom` -> `plan` (where the armed
  or running plan is placed: sim_bridge.simulation.Simulation.plan_frame), `odom` -> `com`
  (the whole-robot CoM the plan is about, with the base's attitude) and every moving joint's
  parent -> child (URDF origin x the motion of its position).

The tree is REP 105's: odom -> base_link -> the links; plans (/jump_trajectory, /jump_markers,
/jump_joint_trajectory) are in `plan`. Every stamp is the simulated time. The messages are
built once; a publish writes the numbers into a serialized template (the CDR bytes of the
message, whose float64 fields sit at fixed offsets) and publishes those bytes: about 40 us for
the wheel biped's 9 transforms, where building and serializing the message objects took about
400 us.
"""

import struct

import numpy as np
from geometry_msgs.msg import TransformStamped
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from std_msgs.msg import String
from tf2_msgs.msg import TFMessage

from sim_bridge.frames import FrameSource
from srb_jump_planner.urdf import BASE_LINK, UrdfTree
from srb_jump_ros.msg_convert import PLAN_FRAME

ODOM, COM_FRAME = "odom", "com"
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
TF_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)  # tf2_ros's


def transform(parent, child, xyz=(0.0, 0.0, 0.0), quat=(1.0, 0.0, 0.0, 0.0), stamp=None):
    """TransformStamped parent -> child (quaternion w, x, y, z)."""
    t = TransformStamped()
    if stamp is not None:
        t.header.stamp = stamp
    t.header.frame_id, t.child_frame_id = parent, child
    v, r = t.transform.translation, t.transform.rotation
    v.x, v.y, v.z = (float(x) for x in xyz)
    r.w, r.x, r.y, r.z = (float(x) for x in quat)
    return t


class TfTemplate:
    """A TFMessage serialized once, whose stamps, translations and rotations are rewritten.

    The offsets are found by serializing the message with distinct marker values in every
    number and looking them up in the bytes, so the layout is the middleware's own.
    """

    def __init__(self, frames):
        """`frames`: (parent, child) per transform, in the order of the numbers given later."""
        n = len(frames)
        marks = 1e300 * (1.0 + np.arange(7 * n) / (7.0 * n + 1.0))  # none equals a real value
        msg = TFMessage(transforms=[
            transform(p, c, marks[7 * i:7 * i + 3], marks[7 * i + 3:7 * i + 7])
            for i, (p, c) in enumerate(frames)])
        sec_mark, nsec_mark = 0x5EC0_0000, 0x7A11_0000
        for i, t in enumerate(msg.transforms):
            t.header.stamp.sec, t.header.stamp.nanosec = sec_mark + i, nsec_mark + i
        raw = serialize_message(msg)
        self._bytes = bytearray(raw)
        self._numbers = self._find(raw, marks.astype("<f8").tobytes(), 8, 7 * n)
        self._sec = self._find(raw, np.arange(sec_mark, sec_mark + n, dtype="<i4").tobytes(), 4, n)
        self._nsec = self._find(raw, np.arange(nsec_mark, nsec_mark + n, dtype="<u4").tobytes(),
                                4, n)
        self._view = np.frombuffer(self._bytes, dtype=np.uint8)

    @staticmethod
    def _find(raw, packed, size, count):
        offsets = []
        for k in range(count):
            at = raw.find(packed[k * size:(k + 1) * size])
            if at < 0 or raw.find(packed[k * size:(k + 1) * size], at + 1) >= 0:
                raise RuntimeError("TFMessage template: a marker is missing or repeated")
            offsets.append(at)
        return (np.array(offsets)[:, None] + np.arange(size)).ravel()

    def fill(self, sec, nanosec, xyz, quat):
        """The serialized message with one stamp and (n, 3) translations, (n, 4) w x y z."""
        view = self._view
        numbers = np.concatenate([xyz, quat], axis=1)  # the markers were placed in this order
        view[self._numbers] = numbers.astype("<f8", copy=False).view(np.uint8).ravel()
        n = len(xyz)
        view[self._sec] = np.frombuffer(struct.pack("<i", sec) * n, np.uint8)
        view[self._nsec] = np.frombuffer(struct.pack("<I", nanosec) * n, np.uint8)
        return bytes(self._bytes)


class RobotFrames:
    """sim_node's /robot_description, /tf_static and /tf; see the module docstring."""

    def __init__(self, node, sim, description, stamp):
        self.tree = tree = UrdfTree(description)
        self.source = FrameSource(sim, tree)
        self.sim = sim
        static = [transform(j.parent, j.child, j.xyz, j.quat, stamp) for j in tree.fixed]
        if tree.root != BASE_LINK:
            static.append(transform(BASE_LINK, tree.root, stamp=stamp))
        # Published once, latched: late subscribers (RViz, a recorder) get them on joining.
        self.pub_description = node.create_publisher(String, "robot_description", LATCHED)
        self.pub_description.publish(String(data=description))
        self.pub_static = node.create_publisher(TFMessage, "/tf_static", LATCHED)
        self.pub_static.publish(TFMessage(transforms=static))
        self.pub = node.create_publisher(TFMessage, "/tf", TF_QOS)
        frames = [(ODOM, BASE_LINK), (ODOM, PLAN_FRAME), (ODOM, COM_FRAME)]
        frames += [(j.parent, j.child) for j in tree.moving]
        self.template = TfTemplate(frames)
        n = len(frames)
        self._xyz, self._quat = np.zeros((n, 3)), np.zeros((n, 4))

    def publish(self, stamp):
        """Publish /tf at `stamp` (builtin_interfaces/Time) from the simulation's state."""
        xyz, quat = self._xyz, self._quat
        xyz[0], quat[0] = self.source.base()
        xyz[1], yaw = self.sim.plan_frame()
        quat[1, 0], quat[1, 3] = np.cos(0.5 * yaw), np.sin(0.5 * yaw)
        xyz[2], quat[2] = self.source.com(), quat[0]
        xyz[3:], quat[3:] = self.tree.transforms(self.source.joint_positions())
        self.pub.publish(self.template.fill(stamp.sec, stamp.nanosec, xyz, quat))
