"""Small conv encoders of one camera image (no torchvision), and the random-shift augmentation.

:class:`ConvStack`: four stride-2 convolutions take an ``S x S`` RGB image to a feature map of
side ``ceil(S / 16)``. :class:`ConvImageEncoder` turns its cells into transformer tokens (a
1x1 convolution to ``d_model``, row-major); :class:`ConvImageFeatures` flattens the whole map
into one vector, keeping where in the image each feature is; :class:`KeypointImageFeatures`
reads a finer map (side ``ceil(S / 4)``) as spatial-softmax keypoints, the expected image
coordinates of each of its channels (Levine et al. 2016; robomimic's default image encoder).
"""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F
from numpy.typing import NDArray
from torch import nn

_MEAN, _STD = 0.5, 0.25  # pixel normalisation after scaling to [0, 1]
N_CONVS = 4


def prepare_images(frames: NDArray[np.uint8], size: int) -> torch.Tensor:
    """``(T, H, W, 3)`` uint8 frames -> ``(T, 3, size, size)`` uint8, area-resized."""
    x = torch.from_numpy(np.array(frames, dtype=np.uint8, copy=True)).permute(0, 3, 1, 2)
    if x.shape[-2:] == (size, size):
        return x.contiguous()
    resized = F.interpolate(x.float(), size=(size, size), mode="area")
    return resized.round().clamp(0, 255).to(torch.uint8)


def normalised(images: torch.Tensor, size: int) -> torch.Tensor:
    """``(B, 3, S', S')`` uint8 images -> ``(B, 3, size, size)``, normalised.

    Pixels scaled to ``[0, 1]``, less ``_MEAN``, over ``_STD``; another size is area-resized
    first.
    """
    x = images.float() / 255.0
    if x.shape[-2:] != (size, size):
        x = F.interpolate(x, size=(size, size), mode="area")
    return (x - _MEAN) / _STD


def feature_side(image_size: int) -> int:
    """The side of :class:`ConvStack`'s feature map for ``image_size`` [px] images."""
    side = image_size
    for _ in range(N_CONVS):
        side = (side + 1) // 2  # kernel 3, stride 2, padding 1
    return side


def random_shift(images: torch.Tensor, pad: int, generator: torch.Generator) -> torch.Tensor:
    """Each of ``(B, 3, S, S)`` images moved by its own whole-pixel shift in ``[-pad, pad]²``.

    The image is padded by repeating its border pixels and cut back to ``S x S`` at the drawn
    offset (DrQ, Kostrikov et al. 2021): the same scene seen from a camera a few pixels off,
    so that a policy trained on few demos does not key on exact pixel positions.
    """
    if pad == 0:
        return images
    b, _, height, width = images.shape
    padded = F.pad(images, (pad, pad, pad, pad), mode="replicate")  # in the images' dtype
    offsets = torch.randint(0, 2 * pad + 1, (b, 2), generator=generator).tolist()
    # One slice an image: 4x faster than one gather over broadcast index tensors.
    crops = [padded[i, :, r : r + height, c : c + width] for i, (r, c) in enumerate(offsets)]
    return torch.stack(crops)


class ConvStack(nn.Module):
    """``(B, 3, S', S')`` uint8 images -> ``(B, channels, s, s)`` features, ``s = ceil(S / 16)``.

    Images of another size than ``image_size`` (``S``) are area-resized to it first.
    """

    def __init__(self, image_size: int, channels: int) -> None:
        super().__init__()
        widths = [3, max(channels // 4, 8), max(channels // 2, 16), channels, channels]
        layers: list[nn.Module] = []
        for c_in, c_out in zip(widths[:-1], widths[1:], strict=True):
            layers += [nn.Conv2d(c_in, c_out, 3, stride=2, padding=1), nn.ReLU()]
        self.convs = nn.Sequential(*layers)
        self.image_size = image_size
        self.side = feature_side(image_size)

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        """The feature map of ``images``."""
        result: torch.Tensor = self.convs(normalised(images, self.image_size))
        return result


class ConvImageEncoder(nn.Module):
    """``(B, 3, S, S)`` uint8 images -> ``(B, ceil(S/16)², d_model)`` tokens."""

    def __init__(self, image_size: int, channels: int, d_model: int) -> None:
        super().__init__()
        self.stack = ConvStack(image_size, channels)
        self.project = nn.Conv2d(channels, d_model, 1)
        self.n_tokens = self.stack.side**2

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        """Tokens of ``images``."""
        return self.project(self.stack(images)).flatten(2).transpose(1, 2)


class ConvImageFeatures(nn.Module):
    """``(B, 3, S, S)`` uint8 images -> ``(B, width)``: the flattened map, projected, normed."""

    def __init__(self, image_size: int, channels: int, width: int) -> None:
        super().__init__()
        self.stack = ConvStack(image_size, channels)
        self.project = nn.Linear(channels * self.stack.side**2, width)
        self.norm = nn.LayerNorm(width)

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        """One feature vector per image."""
        result: torch.Tensor = self.norm(self.project(self.stack(images).flatten(1)))
        return result


class KeypointImageFeatures(nn.Module):
    """``(B, 3, S, S)`` uint8 images -> ``(B, width)``: spatial-softmax keypoints, projected.

    Two stride-2 and two stride-1 convolutions keep a map of side ``ceil(S / 4)`` (21 at
    84 px), so that an object a few pixels across still has cells of its own; each of
    ``keypoints`` channels of a 1x1 convolution over it becomes a softmax over the map, and its
    feature the expected ``(x, y)`` in ``[-1, 1]``: sub-pixel positions, which a policy that
    must grasp what it sees in a small image needs more than what a flattened map keeps.
    With ``presence``, each map's largest logit comes too: how strongly its channel finds
    what it looks for, which a position alone does not say (on stack-flipped, the order of
    the blocks shows only in which colour of the goal's stack is on top).
    """

    def __init__(
        self, image_size: int, channels: int, width: int, keypoints: int, presence: bool = False
    ) -> None:
        super().__init__()
        half = max(channels // 2, 8)
        widths_strides = ((3, half, 2), (half, channels, 2), (channels, channels, 1))
        layers: list[nn.Module] = []
        for c_in, c_out, stride in widths_strides:
            layers += [nn.Conv2d(c_in, c_out, 3, stride=stride, padding=1), nn.ReLU()]
        layers.append(nn.Conv2d(channels, keypoints, 1))
        self.convs = nn.Sequential(*layers)
        self.image_size = image_size
        self.log_temperature = nn.Parameter(torch.zeros(()))
        self.presence = presence
        self.project = nn.Linear((3 if presence else 2) * keypoints, width)
        self.norm = nn.LayerNorm(width)

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        """One feature vector per image."""
        logits = self.convs(normalised(images, self.image_size))
        points = spatial_soft_argmax(logits, self.log_temperature.exp())
        if self.presence:
            points = torch.cat([points, logits.flatten(2).amax(-1)], dim=-1)
        result: torch.Tensor = self.norm(self.project(points))
        return result


def spatial_soft_argmax(logits: torch.Tensor, temperature: torch.Tensor) -> torch.Tensor:
    """``(B, K, H, W)`` maps -> ``(B, 2K)``: each map's expected ``(x, y)`` in ``[-1, 1]``.

    The expectation is under the softmax of the map over its cells (divided by
    ``temperature``): ``x`` runs along the width, ``y`` down the height; all ``x`` first.
    """
    b, k, height, width = logits.shape
    weights = torch.softmax(logits.flatten(2) / temperature, dim=-1).view(b, k, height, width)
    xs = torch.linspace(-1.0, 1.0, width, device=logits.device)
    ys = torch.linspace(-1.0, 1.0, height, device=logits.device)
    return torch.cat([weights.sum(2) @ xs, weights.sum(3) @ ys], dim=-1)
