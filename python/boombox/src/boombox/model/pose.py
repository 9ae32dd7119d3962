"""The pose network: an event's log-mel features -> where the block came to rest, what it is, which face
is up, and how sure the network is of the centre.

``PoseNet`` reads the first ``frames`` frames of the features (the impacts; the later frames add little)
with a small convolutional trunk that keeps the layout of channels, mel bands and time until its head —
no pooling over time or frequency, where the position lies — and a two-layer head. Its raw output
(``RAW_ENTRIES``) is the centre in units of ``position_scale`` and the log of its variance, the yaw as
(cos, sin) of 2 yaw and of 4 yaw (a square footprint repeats every quarter turn, any other every half
turn), and logits of the shape and of the block axis that points up.

``PoseEnsemble`` is what a bundle exports: one or more trained ``PoseNet``s (BatchNorms folded:
``PoseNet.fused``), each run on the features as recorded and on views of the box's mirror images
(opposite microphones swapped; ``mirror_channels``, ``views_of``), their outputs brought back to the
box's frame and averaged into the bundle's output (``POSE_LAYOUT``: the
entries ``boombox_rs.decode_pose`` reads). The variance of the centre it reports is the mean of the
passes' own variances plus the spread of their centres.
"""

from __future__ import annotations

import copy
import dataclasses
import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import torch
from torch import nn

import boombox_rs

#: The entries of a pose bundle's output, in order: the layout ``boombox_rs.decode_pose`` reads.
POSE_LAYOUT: tuple[str, ...] = tuple(boombox_rs.POSE_ENTRIES)
# The networks below write the entries by position: a wheel with another layout must not export silently.
_WRITTEN: tuple[str, ...] = ("x", "y", "var_xy", "cos_2yaw", "sin_2yaw", "cos_4yaw", "sin_4yaw")
_WRITTEN += ("p_cube", "p_small_cuboid", "p_large_cuboid", "p_up_x", "p_up_y", "p_up_z")
if POSE_LAYOUT != _WRITTEN:
    raise ImportError(f"boombox_rs.POSE_ENTRIES is {POSE_LAYOUT}, expected {_WRITTEN} (rebuild the wheel: make wheel)")
#: The entries of ``PoseNet``'s raw output.
RAW_ENTRIES: tuple[str, ...] = (
    "x_scaled",
    "y_scaled",
    "log_var_scaled",
    "cos_2yaw",
    "sin_2yaw",
    "cos_4yaw",
    "sin_4yaw",
    "logit_cube",
    "logit_small_cuboid",
    "logit_large_cuboid",
    "logit_up_x",
    "logit_up_y",
    "logit_up_z",
)
#: Shapes in the order of the shape logits (``boombox_rs``'s shape index).
SHAPES: tuple[str, ...] = ("cube", "small_cuboid", "large_cuboid")
#: The block axis named by a face ("+x" .. "-z").
AXES = "xyz"


#: Units of the timing branch's layer (``PoseNet``'s ``timing``).
TIMING_UNITS = 32


def _conv(inputs: int, outputs: int, stride: int | tuple[int, int]) -> nn.Sequential:
    return nn.Sequential(
        nn.Conv2d(inputs, outputs, kernel_size=3, stride=stride, padding=1, bias=False),
        nn.BatchNorm2d(outputs),
        nn.ReLU(),
    )


class PoseNet(nn.Module):
    """Features [B, C, n_mels, F] (F >= ``frames``) -> the raw pose output [B, 13] (``RAW_ENTRIES``).

    The trunk: BatchNorm of the input, then six 3 x 3 convolutions of ``width``, ``width``, 2 ``width``,
    2 ``width``, 2 ``width``, 2 ``width`` channels, the first halving the mel axis and the third, fifth and
    sixth halving both axes; flattened (channels x mels x frames stay apart), dropout, a hidden layer of
    ``hidden`` units, dropout and the linear head. With ``binarise`` the features are first cut to 0 or 1
    at that level (what is left is where and when there is sound, not how loud). With ``timing`` > 0 the
    network also reads that many timing inputs [B, timing] (``boombox.timing``: the mic pairs' GCC-PHAT
    delays and peaks) through a branch (BatchNorm, a linear layer of ``TIMING_UNITS`` and a ReLU) whose
    output joins the flattened trunk before the hidden layer.
    """

    def __init__(
        self,
        *,
        in_channels: int = 4,
        n_mels: int = 128,
        frames: int = 32,
        width: int = 24,
        hidden: int = 256,
        dropout: float = 0.2,
        position_scale: float = 0.05,
        binarise: float | None = None,
        timing: int = 0,
    ) -> None:
        super().__init__()
        if timing < 0:
            raise ValueError(f"timing must be at least 0 inputs, got {timing}")
        if binarise is not None and not 0.0 <= binarise < 1.0:
            raise ValueError(f"binarise must be None or a feature level in [0, 1), got {binarise}")
        for name, value in (("in_channels", in_channels), ("n_mels", n_mels), ("frames", frames), ("width", width)):
            if value < 1:
                raise ValueError(f"{name} must be at least 1, got {value}")
        if not position_scale > 0:
            raise ValueError(f"position_scale must be > 0 m, got {position_scale}")
        self.in_channels, self.n_mels, self.frames = in_channels, n_mels, frames
        self.position_scale = position_scale
        #: Features above this level read as 1 and the rest as 0 (the amplitude ablation), or None: as they are.
        self.binarise = binarise
        w = width
        self.trunk = nn.Sequential(
            nn.BatchNorm2d(in_channels),
            _conv(in_channels, w, (2, 1)),
            _conv(w, w, 1),
            _conv(w, 2 * w, 2),
            _conv(2 * w, 2 * w, 1),
            _conv(2 * w, 2 * w, 2),
            _conv(2 * w, 2 * w, 2),
        )
        with torch.no_grad():
            flat = self.trunk(torch.zeros(2, in_channels, n_mels, frames)).flatten(1).shape[1]
        #: The timing inputs the network reads (0: none, the bundle's network).
        self.timing = timing
        self.timing_branch = (
            nn.Sequential(nn.BatchNorm1d(timing), nn.Linear(timing, TIMING_UNITS), nn.ReLU()) if timing else None
        )
        self.head = nn.Sequential(
            nn.Flatten(),
            nn.Dropout(dropout),
            nn.Linear(flat + (TIMING_UNITS if timing else 0), hidden),
            nn.ReLU(),
            nn.Dropout(dropout),
            nn.Linear(hidden, len(RAW_ENTRIES)),
        )

    def forward(self, features: torch.Tensor, timing: torch.Tensor | None = None) -> torch.Tensor:
        """The raw output [B, 13] of features [B, C, n_mels, F] (the first ``frames`` frames are read) and,
        for a network with the timing branch, its timing inputs [B, ``timing``]."""
        return self.head[-1](self.hidden(features, timing))

    def hidden(self, features: torch.Tensor, timing: torch.Tensor | None = None) -> torch.Tensor:
        """The last hidden layer [B, hidden] (after its ReLU and dropout) of features [B, C, n_mels, F]
        (and timing inputs [B, ``timing``] where the network reads them)."""
        if (timing is None) != (self.timing_branch is None):
            raise ValueError(
                f"the network reads {self.timing} timing inputs, got "
                + ("none" if timing is None else f"timing of shape {tuple(timing.shape)}")
            )
        if timing is not None and (timing.shape[0] != features.shape[0] or timing.shape[1:] != (self.timing,)):
            raise ValueError(f"timing of shape {tuple(timing.shape)}, expected [{features.shape[0]}, {self.timing}]")
        if features.shape[1] != self.in_channels or features.shape[2] != self.n_mels:
            raise ValueError(
                f"features of {features.shape[1]} channels x {features.shape[2]} mel bands, the network takes "
                f"{self.in_channels} x {self.n_mels}"
            )
        if features.shape[3] < self.frames:
            raise ValueError(f"features of {features.shape[3]} frames, the network reads the first {self.frames}")
        x = features[:, :, :, : self.frames]
        if self.binarise is not None:
            x = (x > self.binarise).to(x.dtype)
        z = self.trunk(x).flatten(1)
        if self.timing_branch is not None and timing is not None:
            z = torch.cat([z, self.timing_branch(timing)], dim=1)
        return self.head[1:-1](z)

    def fused(self) -> PoseNet:
        """A copy in eval mode with each convolution's BatchNorm folded into it (what a bundle runs: the same
        function to float rounding, and tract runs a folded convolution several times faster)."""
        from torch.nn.utils.fusion import fuse_conv_bn_eval

        net = copy.deepcopy(self).eval()
        for i, block in enumerate(net.trunk):
            if isinstance(block, nn.Sequential) and isinstance(block[0], nn.Conv2d):
                conv, bn = block[0], block[1]
                if not isinstance(bn, nn.BatchNorm2d):
                    raise TypeError(f"trunk block {i}: a Conv2d followed by {type(bn).__name__}, not a BatchNorm2d")
                net.trunk[i] = nn.Sequential(fuse_conv_bn_eval(conv, bn), block[2])
        return net

    def bundle_output(self, raw: torch.Tensor) -> torch.Tensor:
        """The bundle's entries [B, 13] (``POSE_LAYOUT``) of raw outputs [B, 13]: the centre in metres,
        its variance in m², the yaw vectors as they are, the shape and up-axis probabilities."""
        s = self.position_scale
        return torch.cat(
            [
                raw[:, 0:2] * s,
                torch.exp(raw[:, 2:3]) * (s * s),
                raw[:, 3:7],
                torch.softmax(raw[:, 7:10], dim=1),
                torch.softmax(raw[:, 10:13], dim=1),
            ],
            dim=1,
        )


def unmirror(raw: torch.Tensor, flip_x: bool, flip_y: bool) -> torch.Tensor:
    """The raw output of a mirrored input brought back to the box's frame: x negated by a mirror in x,
    y by one in y, and the yaw's sines negated by one mirror (two make a half turn, which keeps them)."""
    if not (flip_x or flip_y):
        return raw
    sign = torch.ones(raw.shape[1], dtype=raw.dtype, device=raw.device)
    if flip_x:
        sign[0] = -1.0
    if flip_y:
        sign[1] = -1.0
    if flip_x != flip_y:
        sign[4] = -1.0
        sign[6] = -1.0
    return raw * sign


@dataclasses.dataclass(frozen=True)
class Mirror:
    """One view of the box: the channel order that shows the features as its mirror image would sound
    (``channels[c]`` is the channel heard at channel ``c``), and which axes it flips."""

    channels: tuple[int, ...]
    flip_x: bool
    flip_y: bool


#: How many views of the box an ensemble may run each network on: the box as recorded; it and its half
#: turn (both mirrors at once); it and its three mirror images.
VIEW_COUNTS = (1, 2, 4)


def views_of(box: boombox_rs.BoxDescription, count: int) -> list[Mirror]:
    """The ``count`` views (``VIEW_COUNTS``) of the box: [as recorded], [as recorded, half turn], or the
    four of ``mirrors``. More than one needs a mic layout symmetric in x and y; an error says so."""
    if count not in VIEW_COUNTS:
        raise ValueError(f"views must be one of {VIEW_COUNTS}, got {count}")
    found = mirrors(box)
    if count == 1:
        return found[:1]
    if len(found) < 4:
        raise ValueError(
            f"{count} views need a mic layout symmetric in x and y (boombox_rs.mirror_channels); this box has "
            f"{len(found)} view(s): use 1"
        )
    return [found[0], found[3]] if count == 2 else found


def mirrors(box: boombox_rs.BoxDescription) -> list[Mirror]:
    """The box as it is and its mirror images in x, in y and in both (a half turn), as far as its mic
    layout is symmetric (``boombox_rs.mirror_channels``); the box as it is first."""
    identity = tuple(range(len(box.mics.to_dict()["mics"])))
    views = [Mirror(identity, False, False)]
    px = boombox_rs.mirror_channels(box, "x")
    py = boombox_rs.mirror_channels(box, "y")
    if px is not None:
        views.append(Mirror(tuple(px), True, False))
    if py is not None:
        views.append(Mirror(tuple(py), False, True))
    if px is not None and py is not None:
        views.append(Mirror(tuple(px[c] for c in py), True, True))
    return views


class PoseEnsemble(nn.Module):
    """The exported network: ``members`` (trained ``PoseNet``s) each run on every view of ``views``,
    averaged into the bundle's output [B, 13] (``POSE_LAYOUT``); ``var_xy`` is ``variance_scale`` times the
    mean variance of the passes plus the variance of their centres (averaged over x and y). The scale is
    what calibrates the variance on held-out drops (``boombox.pose_eval.fit_variance_scale``): the passes'
    own variances are learnt on training drops seen through dropout, where the errors are larger."""

    def __init__(self, members: Sequence[PoseNet], views: Sequence[Mirror], *, variance_scale: float = 1.0) -> None:
        super().__init__()
        if not members:
            raise ValueError("a pose ensemble needs at least one network, got none")
        if not views:
            raise ValueError("a pose ensemble needs at least one view of the box, got none")
        self.members = nn.ModuleList(members)
        self.views = list(views)
        for i, view in enumerate(self.views):
            self.register_buffer(f"channels_{i}", torch.tensor(view.channels, dtype=torch.long), persistent=False)
        self.variance_scale = 1.0
        self.set_variance_scale(variance_scale)

    @property
    def nets(self) -> list[PoseNet]:
        """The member networks (``members`` is their ModuleList, whose items are typed as any Module)."""
        nets = [m for m in self.members if isinstance(m, PoseNet)]
        if len(nets) != len(self.members):
            raise TypeError("every member of a pose ensemble must be a PoseNet")
        return nets

    @property
    def frames(self) -> int:
        """The feature frames the ensemble reads: its longest-reading member's."""
        return max(net.frames for net in self.nets)

    def set_variance_scale(self, scale: float) -> None:
        """Sets the factor of the reported variance (finite and > 0)."""
        if not (math.isfinite(scale) and scale > 0):
            raise ValueError(f"the variance scale must be finite and > 0, got {scale}")
        self.variance_scale = float(scale)

    @property
    def timing(self) -> int:
        """The timing inputs the members read (``PoseNet.timing``; one number for all)."""
        widths = {net.timing for net in self.nets}
        if len(widths) != 1:
            raise ValueError(f"the members read different numbers of timing inputs: {sorted(widths)}")
        return widths.pop()

    def passes(self, features: torch.Tensor, timing: torch.Tensor | None = None) -> torch.Tensor:
        """The bundle entries of every (member, view) pass: [P, B, 13]."""
        if timing is not None and len(self.views) > 1:
            raise ValueError(f"timing inputs are not mirrored: run a timing network on 1 view, not {len(self.views)}")
        outs = []
        for member in self.nets:
            for i, view in enumerate(self.views):
                channels = getattr(self, f"channels_{i}")
                x = features if view.channels == tuple(range(len(view.channels))) else features[:, channels]
                raw = unmirror(member(x, timing), view.flip_x, view.flip_y)
                outs.append(member.bundle_output(raw))
        return torch.stack(outs)

    def forward(self, features: torch.Tensor, timing: torch.Tensor | None = None) -> torch.Tensor:
        """The bundle output [B, 13] of features [B, C, n_mels, frames] (and timing inputs, for members
        with the timing branch)."""
        p = self.passes(features, timing)
        mean = p.mean(dim=0)
        variance = mean[:, 2:3]
        if p.shape[0] > 1:
            variance = variance + p[:, :, 0:2].var(dim=0, unbiased=False).mean(dim=1, keepdim=True)
        return torch.cat([mean[:, 0:2], self.variance_scale * variance, mean[:, 3:]], dim=1)


@dataclasses.dataclass
class PoseTargets:
    """The training targets of samples: centre [N, 2] m, yaw [N] rad, shape index [N], the block axis that
    points up [N] (0, 1, 2), the axes whose faces look like it from above [N, 3] (a cube's three, a
    square-ended cuboid's two sides) and whether the footprint is square [N] (yaw period pi/2)."""

    xy: np.ndarray
    yaw: np.ndarray
    shape: np.ndarray
    up: np.ndarray
    up_alike: np.ndarray
    square: np.ndarray

    @classmethod
    def of(cls, samples: Sequence[dict[str, Any]], box: boombox_rs.BoxDescription) -> PoseTargets:
        """The targets of data set ``samples`` (each with a ``truth`` and a ``shape``) of the box ``box``."""
        blocks = box.blocks
        rows = []
        for s in samples:
            truth, shape = s.get("truth"), s.get("shape")
            if truth is None or shape is None:
                raise ValueError(f"sample {s.get('index')} has no truth pose or shape: a pose network needs both")
            face = truth["face_up"]
            axis = AXES.index(face[1])
            size = blocks[shape]
            alike = [abs(size[k] - size[axis]) <= 1e-6 * max(size[k], size[axis]) for k in range(3)]
            period = boombox_rs.yaw_period(shape, face, blocks=blocks)
            rows.append(
                (truth["x"], truth["y"], truth["yaw"], SHAPES.index(shape), axis, alike, period < math.pi - 1e-9)
            )
        return cls(
            xy=np.array([[r[0], r[1]] for r in rows], dtype=np.float32).reshape(-1, 2),
            yaw=np.array([r[2] for r in rows], dtype=np.float32),
            shape=np.array([r[3] for r in rows], dtype=np.int64),
            up=np.array([r[4] for r in rows], dtype=np.int64),
            up_alike=np.array([r[5] for r in rows], dtype=bool).reshape(-1, 3),
            square=np.array([r[6] for r in rows], dtype=bool),
        )

    def batch(self, rows: np.ndarray | torch.Tensor) -> dict[str, torch.Tensor]:
        """The targets of ``rows`` as tensors."""
        i = np.asarray(rows)
        return {
            "xy": torch.from_numpy(self.xy[i]),
            "yaw": torch.from_numpy(self.yaw[i]),
            "shape": torch.from_numpy(self.shape[i]),
            "up_alike": torch.from_numpy(self.up_alike[i]),
            "square": torch.from_numpy(self.square[i]),
        }


def mirror_batch(
    features: torch.Tensor, targets: dict[str, torch.Tensor], view: Mirror, which: torch.Tensor
) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
    """Features and targets with the samples ``which`` (bool [B]) shown as ``view``'s mirror image of the
    box: their channels reordered, their centre and yaw mirrored."""
    if not bool(which.any()):
        return features, targets
    features = features.clone()
    features[which] = features[which][:, list(view.channels)]
    xy, yaw = targets["xy"].clone(), targets["yaw"].clone()
    if view.flip_x:
        xy[which, 0] = -xy[which, 0]
    if view.flip_y:
        xy[which, 1] = -xy[which, 1]
    if view.flip_x != view.flip_y:
        yaw[which] = -yaw[which]
    return features, targets | {"xy": xy, "yaw": yaw}


#: Weights of the loss terms: centre (squared error, scaled), its variance (Gaussian NLL about the
#: detached centre), yaw, shape and resting face.
LOSS_WEIGHTS = {"centre": 1.0, "variance": 0.1, "yaw": 0.5, "shape": 0.3, "up": 0.1}


def pose_loss(raw: torch.Tensor, targets: dict[str, torch.Tensor], position_scale: float) -> dict[str, torch.Tensor]:
    """The loss terms of raw outputs [B, 13] against ``targets`` (``PoseTargets.batch``) and their
    weighted sum ("loss"):

    - centre: the squared error of the centre in units of ``position_scale``;
    - variance: the Gaussian negative log-likelihood of that error under the predicted variance, the
      centre detached (the variance learns how far off the centre is without pulling the centre);
    - yaw: the squared error of (cos 4 yaw, sin 4 yaw) for a square footprint, else of (cos 2 yaw,
      sin 2 yaw) plus half that of the 4 yaw pair;
    - shape: cross-entropy;
    - up: minus the log of the probability of the axes that look like the true one from above.
    """
    xy = targets["xy"] / position_scale
    err2 = (raw[:, 0:2] - xy).square().sum(dim=1)
    centre = err2.mean()
    log_var = raw[:, 2]
    variance = ((raw[:, 0:2].detach() - xy).square().sum(dim=1) * torch.exp(-log_var) / 2 + log_var).mean()
    yaw = targets["yaw"]
    l2 = (raw[:, 3] - torch.cos(2 * yaw)).square() + (raw[:, 4] - torch.sin(2 * yaw)).square()
    l4 = (raw[:, 5] - torch.cos(4 * yaw)).square() + (raw[:, 6] - torch.sin(4 * yaw)).square()
    yaw_loss = torch.where(targets["square"], l4, l2 + 0.5 * l4).mean()
    shape = nn.functional.cross_entropy(raw[:, 7:10], targets["shape"])
    log_p = torch.log_softmax(raw[:, 10:13], dim=1)
    up = -torch.logsumexp(log_p.masked_fill(~targets["up_alike"], float("-inf")), dim=1).mean()
    terms = {"centre": centre, "variance": variance, "yaw": yaw_loss, "shape": shape, "up": up}
    weighted = [LOSS_WEIGHTS[k] * v for k, v in terms.items()]
    terms["loss"] = sum(weighted[1:], start=weighted[0])
    return terms
