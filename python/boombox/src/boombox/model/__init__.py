"""The networks: the pose network (``pose``: features -> the block's pose, shape, resting face and the
uncertainty of its centre; what ships) and the paper's image network (``paper``: features -> an RGB or a
depth image), chosen by ``--arch pose|paper``."""

from boombox.model.paper import ENCODER_CHANNELS, EncoderDecoder, Target, output_channels, parameter_count
from boombox.model.pose import POSE_LAYOUT, VIEW_COUNTS, PoseEnsemble, PoseNet, PoseTargets, views_of

ARCHS = ("pose", "paper")

__all__ = [
    "ARCHS",
    "ENCODER_CHANNELS",
    "POSE_LAYOUT",
    "VIEW_COUNTS",
    "EncoderDecoder",
    "PoseEnsemble",
    "PoseNet",
    "PoseTargets",
    "Target",
    "output_channels",
    "parameter_count",
    "views_of",
]
