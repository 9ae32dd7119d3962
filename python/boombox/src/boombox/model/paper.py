"""The paper's network: the encoder-decoder of Chen et al. (CoRL 2021), one per output (RGB or depth).

Seven encoder stages halve the 128 x 128 log-mel input down to 1 x 1; seven decoder levels of
transposed convolutions double it back up to a 128 x 128 image. At every decoder level but the last a
side branch predicts a coarse 3-channel image of the next resolution (3 x 3 convolution, bias-free
4 x 4 stride-2 transposed convolution, sigmoid) that is concatenated to the main branch, as in the
authors' ``model_utils.EncoderDecoder``.
"""

from __future__ import annotations

from typing import Literal

import torch
from torch import nn

Target = Literal["rgb", "depth"]

#: Output channels of the seven encoder stages (each halves the resolution).
ENCODER_CHANNELS: tuple[int, ...] = (32, 32, 64, 128, 128, 128, 128)
#: Output channels of the first six decoder levels (the seventh gives the image).
DECODER_CHANNELS: tuple[int, ...] = (128, 128, 128, 64, 32, 16)
#: Channels of each side branch's coarse prediction.
SIDE_CHANNELS = 3
#: Output channels per target.
OUTPUT_CHANNELS: dict[str, int] = {"rgb": 3, "depth": 1}


def as_target(name: str) -> Target:
    """``name`` as a ``Target``: "rgb" or "depth", else ValueError."""
    if name == "rgb":
        return "rgb"
    if name == "depth":
        return "depth"
    raise ValueError(f"target must be one of {sorted(OUTPUT_CHANNELS)}, got {name!r}")


def output_channels(target: str) -> int:
    """Channels of the image a network for ``target`` ("rgb" or "depth") predicts."""
    try:
        return OUTPUT_CHANNELS[target]
    except KeyError:
        raise ValueError(f"target must be one of {sorted(OUTPUT_CHANNELS)}, got {target!r}") from None


def _conv_bn_relu(inputs: int, outputs: int, kernel: int, stride: int) -> nn.Sequential:
    return nn.Sequential(
        nn.Conv2d(inputs, outputs, kernel_size=kernel, stride=stride, padding=1),
        nn.BatchNorm2d(outputs),
        nn.ReLU(),
    )


def _up(inputs: int, outputs: int, *, bias: bool = True) -> nn.ConvTranspose2d:
    return nn.ConvTranspose2d(inputs, outputs, kernel_size=4, stride=2, padding=1, bias=bias)


class EncoderStage(nn.Sequential):
    """A 4 x 4 stride-2 convolution then a 3 x 3 stride-1 one, each with BatchNorm and ReLU."""

    def __init__(self, inputs: int, outputs: int) -> None:
        super().__init__(_conv_bn_relu(inputs, outputs, 4, 2), _conv_bn_relu(outputs, outputs, 3, 1))


class SideBranch(nn.Sequential):
    """The coarse prediction of one decoder level: 3 x 3 conv to 3 channels, bias-free 2x up, sigmoid."""

    def __init__(self, inputs: int) -> None:
        super().__init__(
            nn.Conv2d(inputs, SIDE_CHANNELS, kernel_size=3, stride=1, padding=1),
            _up(SIDE_CHANNELS, SIDE_CHANNELS, bias=False),
            nn.Sigmoid(),
        )


class EncoderDecoder(nn.Module):
    """The authors' encoder-decoder: features [B, C, 128, 128] -> image [B, K, 128, 128] in [0, 1].

    ``target`` "rgb" gives K = 3 (rgb / 255), "depth" gives K = 1 (mm / depth scale).
    """

    def __init__(self, *, in_channels: int = 4, target: Target = "rgb") -> None:
        super().__init__()
        if in_channels < 1:
            raise ValueError(f"in_channels must be at least 1, got {in_channels}")
        self.in_channels = in_channels
        self.target = target
        self.out_channels = output_channels(target)
        widths = (in_channels, *ENCODER_CHANNELS)
        self.encoder = nn.ModuleList(EncoderStage(a, b) for a, b in zip(widths[:-1], widths[1:], strict=True))
        # Input widths of the decoder levels: the bottleneck, then main branch + side prediction.
        level_inputs = (ENCODER_CHANNELS[-1], *(c + SIDE_CHANNELS for c in DECODER_CHANNELS))
        self.decoder = nn.ModuleList(
            nn.Sequential(_up(a, b), nn.BatchNorm2d(b), nn.ReLU())
            for a, b in zip(level_inputs[:-1], DECODER_CHANNELS, strict=True)
        )
        self.side = nn.ModuleList(SideBranch(a) for a in level_inputs[:-1])
        self.head = nn.Sequential(_up(level_inputs[-1], self.out_channels), nn.Sigmoid())

    def forward(self, features: torch.Tensor) -> torch.Tensor:
        """The predicted image [B, K, H, W] of features [B, C, H, W] (H and W divisible by 128)."""
        x = features
        for stage in self.encoder:
            x = stage(x)
        for level, side in zip(self.decoder, self.side, strict=True):
            x = torch.cat([level(x), side(x)], dim=1)
        return self.head(x)


def parameter_count(module: nn.Module) -> int:
    """The number of trainable parameters of ``module``."""
    return sum(p.numel() for p in module.parameters() if p.requires_grad)
