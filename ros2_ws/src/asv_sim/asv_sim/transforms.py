"""The simulator's TF tree (REP 105), as tf2_msgs/TFMessage messages; nothing here publishes.

    map ──(static, identity)──> odom ──(every state)──> base_link
     └───(static, ENU -> NED)──> ned

- ``map`` (ENU) is the world frame of every standard topic; ``odom`` is REP 105's continuous
  odometry frame: the simulator's state is exact (no drift), so map -> odom is the identity;
- ``base_link`` (FLU) is the vessel's body at the state's pose (``asv_common.frames``);
- ``ned`` is the frame the custom messages (``VesselState.header.frame_id``) state their
  poses in: map's marine twin (same origin, x north, y east, z down), so a tool that reads a
  VesselState finds its frame in the tree.

The static transforms go on ``tf_static`` (latched), the moving one on ``tf``.
"""

from __future__ import annotations

from builtin_interfaces.msg import Time
from geometry_msgs.msg import TransformStamped
from numpy.typing import ArrayLike
from tf2_msgs.msg import TFMessage

from asv_common import frames
from asv_common import standard_msgs as sm


def static_transforms(stamp: Time) -> TFMessage:
    """map -> odom (identity) and map -> ned (the ENU -> NED rotation)."""
    odom = TransformStamped()
    odom.header.stamp, odom.header.frame_id = stamp, frames.WORLD_FRAME
    odom.child_frame_id = frames.ODOM_FRAME
    odom.transform.rotation.w = 1.0
    ned = TransformStamped()
    ned.header.stamp, ned.header.frame_id = stamp, frames.WORLD_FRAME
    ned.child_frame_id = frames.NED_FRAME
    q = ned.transform.rotation
    q.x, q.y, q.z, q.w = frames.ENU_TO_NED_QUATERNION
    return TFMessage(transforms=[odom, ned])


def body_transform(eta: ArrayLike, stamp: Time) -> TFMessage:
    """odom -> base_link at the NED pose eta = [x_n, y_e, psi]."""
    t = TransformStamped()
    t.header.frame_id, t.child_frame_id = frames.ODOM_FRAME, frames.BODY_FRAME
    msg = TFMessage(transforms=[t])
    set_body_transform(msg, eta, stamp)
    return msg


def set_body_transform(msg: TFMessage, eta: ArrayLike, stamp: Time) -> None:
    """``body_transform`` written into an existing message (the per-step one is reused)."""
    t = msg.transforms[0]
    t.header.stamp = stamp
    pose = sm.pose_of(eta)
    t.transform.translation.x, t.transform.translation.y = pose.position.x, pose.position.y
    t.transform.rotation = pose.orientation


__all__ = ["body_transform", "set_body_transform", "static_transforms"]
