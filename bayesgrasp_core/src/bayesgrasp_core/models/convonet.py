r"""Convolutional Occupancy Network with three canonical planes (Peng et al. 2020), as the seed paper uses it.

Coordinates: points in the workspace frame S (metres) are normalised to :math:`u = x / s \in [0, 1]^3` with
:math:`s` the workspace size. Encoder: a point-wise MLP with one local-pooling ResNet block (features max-pooled
over the points of the same ``xy``-plane cell and concatenated back, PointNet-style), then **scatter-mean** of the
point features onto three ``R x R`` grids, the planes :math:`c_{xy}, c_{xz}, c_{yz}`, each refined by one shared
2D U-Net. Point-wise features

.. math:: \psi(P, x) = c_{xy}(P)(u_x, u_y) + c_{xz}(P)(u_x, u_z) + c_{yz}(P)(u_y, u_z)

by bilinear interpolation (``grid_sample``, differentiable in :math:`x`). Decoder: :math:`\psi` and :math:`u` through
ResNet blocks (Peng's ``fc_c`` conditioning: :math:`\psi` added before each block) to the occupancy logit,
:math:`p(o = 1 \mid x, P) = \sigma(\mathrm{logit})`. Trained with binary cross-entropy on occupancy samples.

With ``view_inputs`` (beyond the paper) each point also carries its viewing ray, the unit vector
:math:`(p - c) / \lVert p - c \rVert` from the camera's optical centre c (``viewpoint_S``): a cloud alone does not say
which side of it the camera saw, and the occupancy behind the observed surface is what a single view must complete.

Shapes: clouds (B, N, 3), queries (B, M, 3), planes (B, C, R, R) each, viewpoints (B, 3).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import torch
from torch import Tensor, nn
from torch.nn import functional as F

from bayesgrasp_core.models.depth_view import DepthView
from bayesgrasp_core.models.unet import UNet2d

__all__ = ["ConvONetConfig", "Planes", "ConvONet", "sample_plane", "plane_point_features", "plane_uvs", "normalise_S"]

PLANE_AXES = {"xy": (0, 1), "xz": (0, 2), "yz": (1, 2)}
_PLANE_COLUMNS = {"xy": slice(0, 2), "xz": slice(0, 3, 2), "yz": slice(1, 3)}
"""The coordinates each plane reads as slices (views of the query, no gather): PLANE_AXES, column for column."""


def plane_uvs(u: Tensor) -> list[Tensor]:
    """The (B, M, 2) coordinates of normalised queries u (B, M, 3) on the xy, xz and yz planes (views of u)."""
    return [u[..., columns] for columns in _PLANE_COLUMNS.values()]


@dataclass
class ConvONetConfig:
    """Sizes of the occupancy network (the paper: resolution 128, feature dimension 32)."""

    resolution: int = 32
    """R, cells per side of each plane."""
    feature_dim: int = 16
    """C, channels of the planes (the paper's 32 is 3x slower to train on this CPU)."""
    hidden_dim: int = 32
    """Width of the point encoder and the decoder."""
    unet_depth: int = 3
    """Levels of the plane U-Net."""
    decoder_blocks: int = 3
    """ResNet blocks of the decoder."""
    workspace_size_m: float = 0.30
    """s, the edge of the workspace cube (coordinates are divided by it)."""
    view_inputs: bool = False
    """Also feed each point's viewing ray to the encoder (needs the viewpoint; see the module docstring)."""

    def point_inputs(self) -> int:
        """Inputs per point of the encoder: u, and the viewing ray with view_inputs."""
        return 6 if self.view_inputs else 3

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass
class Planes:
    """The three feature planes of one or more clouds, each (B, C, R, R); cacheable per scene.

    ``viewpoint_S`` (B, 3), metres in S, is where each cloud was seen from (the camera's optical centre), when known:
    the planes encode only the points, and a ratio with ``view_inputs`` reads the view from here. ``depth``, the
    frames the clouds came from (:class:`~bayesgrasp_core.models.depth_view.DepthView`), when known: a ratio with
    ``depth_inputs`` reads what the camera saw in front of and behind its gripper grid from there."""

    xy: Tensor
    xz: Tensor
    yz: Tensor
    viewpoint_S: Tensor | None = None
    depth: DepthView | None = None
    _stacked: Tensor | None = field(default=None, init=False, repr=False, compare=False)

    def as_tuple(self) -> tuple[Tensor, Tensor, Tensor]:
        return self.xy, self.xz, self.yz

    def stacked(self) -> Tensor:
        """The three planes along the batch axis, (3B, C, R, R) (they must have one shape): made once and kept when
        no plane needs gradients (frozen inference, where HMC and the ascent read them hundreds of times per scene),
        made afresh otherwise (training, whose graph must reach the planes)."""
        if self._stacked is not None:
            return self._stacked
        stacked = torch.cat(self.as_tuple())
        if not any(plane.requires_grad for plane in self.as_tuple()):  # a no_grad() cat of trained planes is not kept
            self._stacked = stacked
        return stacked

    def detach(self) -> "Planes":
        return Planes(self.xy.detach(), self.xz.detach(), self.yz.detach(), self.viewpoint_S, self.depth)

    def seen_from(self, viewpoint_S: Tensor | None) -> "Planes":
        """The same planes with their viewpoints (B, 3) in S (None: unknown)."""
        return Planes(self.xy, self.xz, self.yz, viewpoint_S, self.depth)

    def with_depth(self, depth: DepthView | None) -> "Planes":
        """The same planes with the depth frames (batch B) their clouds came from (None: unknown)."""
        return Planes(self.xy, self.xz, self.yz, self.viewpoint_S, depth)

    def select(self, index: Tensor) -> "Planes":
        """The planes (viewpoints, depth frames) of the clouds at index (K,) -> batch K."""
        view = None if self.viewpoint_S is None else self.viewpoint_S[index]
        depth = None if self.depth is None else self.depth.select(index)
        return Planes(self.xy[index], self.xz[index], self.yz[index], view, depth)


def normalise_S(points_S: Tensor, size_m: float) -> Tensor:
    """Workspace coordinates (metres) -> [0, 1]^3."""
    return points_S / size_m


def sample_plane(plane: Tensor, uv: Tensor) -> Tensor:
    """Bilinear features of plane (B, C, R, R) at uv (B, M, 2) in [0, 1]^2 -> (B, M, C). Border padding outside.

    Convention: uv[..., 0] indexes the plane's width (last) axis, uv[..., 1] its height axis.
    """
    grid = (2.0 * uv - 1.0).unsqueeze(1)  # (B, 1, M, 2)
    out = F.grid_sample(plane, grid, mode="bilinear", padding_mode="border", align_corners=False)
    return out.squeeze(2).transpose(1, 2)


def plane_point_features(planes: Planes, x_S: Tensor, workspace_size_m: float) -> Tensor:
    """psi(P, x): the sum of the three planes' bilinear features at queries x_S (B, M, 3) in S -> (B, M, C).

    The three planes are sampled in one ``grid_sample`` call (stacked along the batch axis, :meth:`Planes.stacked`,
    kept per scene in inference): the same arithmetic as three calls, one kernel launch instead of three inside HMC
    (planes of different sizes take three calls).
    """
    uvs = plane_uvs(normalise_S(x_S, workspace_size_m))
    xy, xz, yz = planes.as_tuple()
    if xy.shape == xz.shape == yz.shape:
        b = xy.shape[0]
        stacked = sample_plane(planes.stacked(), torch.cat(uvs))  # (3B, M, C)
        return stacked[:b] + stacked[b:2 * b] + stacked[2 * b:]
    return sample_plane(xy, uvs[0]) + sample_plane(xz, uvs[1]) + sample_plane(yz, uvs[2])


class _ResBlock(nn.Module):
    def __init__(self, dim: int) -> None:
        super().__init__()
        self.fc0 = nn.Linear(dim, dim)
        self.fc1 = nn.Linear(dim, dim)

    def forward(self, x: Tensor) -> Tensor:
        return x + self.fc1(F.relu(self.fc0(F.relu(x))))


class ConvONet(nn.Module):
    """Encoder (cloud -> planes) and decoder (planes, queries -> occupancy logits)."""

    def __init__(self, config: ConvONetConfig | None = None) -> None:
        super().__init__()
        self.config = cfg = config if config is not None else ConvONetConfig()
        h, c = cfg.hidden_dim, cfg.feature_dim
        self.point_in = nn.Linear(cfg.point_inputs(), 2 * h)
        self.block0 = _ResBlock(2 * h)
        self.pool_mix = nn.Linear(4 * h, 2 * h)
        self.block1 = _ResBlock(2 * h)
        self.point_out = nn.Linear(2 * h, c)
        self.plane_unet = UNet2d(c, c, base=c, depth=cfg.unet_depth)
        self.dec_in = nn.Linear(3, h)
        self.dec_c = nn.ModuleList(nn.Linear(c, h) for _ in range(cfg.decoder_blocks))
        self.dec_blocks = nn.ModuleList(_ResBlock(h) for _ in range(cfg.decoder_blocks))
        self.dec_out = nn.Linear(h, 1)

    # ------------------------------------------------------------------------------------------- encoder
    def _cell_index(self, u: Tensor, axes: tuple[int, int]) -> Tensor:
        r = self.config.resolution
        ij = (u[..., list(axes)].clamp(0.0, 1.0 - 1e-6) * r).long()  # (B, N, 2)
        return ij[..., 1] * r + ij[..., 0]  # row = second axis, column = first axis (grid_sample's layout)

    def _scatter_mean(self, feat: Tensor, index: Tensor) -> Tensor:
        """feat (B, N, C), index (B, N) in [0, R^2) -> (B, C, R, R) mean per cell (0 where empty)."""
        b, n, c = feat.shape
        r = self.config.resolution
        sums = feat.new_zeros(b, r * r, c).scatter_add_(1, index[..., None].expand(b, n, c), feat)
        counts = feat.new_zeros(b, r * r, 1).scatter_add_(1, index[..., None], feat.new_ones(b, n, 1))
        return (sums / counts.clamp_min(1.0)).transpose(1, 2).reshape(b, c, r, r)

    def _local_max(self, feat: Tensor, index: Tensor) -> Tensor:
        """Max of feat (B, N, C) over the points sharing a cell, gathered back per point: (B, N, C)."""
        b, n, c = feat.shape
        r = self.config.resolution
        pooled = feat.new_full((b, r * r, c), -1e4).scatter_reduce(
            1, index[..., None].expand(b, n, c), feat, reduce="amax", include_self=True)
        return pooled.gather(1, index[..., None].expand(b, n, c))

    def encode(self, points_S: Tensor, viewpoint_S: Tensor | None = None,
               ray_origins_S: Tensor | None = None) -> Planes:
        """Clouds (B, N, 3) in S (metres), seen from viewpoint_S (B, 3) in S (required with ``view_inputs``) -> the
        three planes (carrying the viewpoints). ray_origins_S (B, N, 3): each point's own camera centre, for a cloud
        fused from several views (:mod:`bayesgrasp_core.multiview`); the rays then start there, not at viewpoint_S."""
        u = normalise_S(points_S, self.config.workspace_size_m)
        idx = {k: self._cell_index(u, axes) for k, axes in PLANE_AXES.items()}
        inputs = u
        if self.config.view_inputs:
            if viewpoint_S is None:
                raise ValueError("this occupancy network reads the view (view_inputs): pass the clouds' viewpoint_S "
                                 "(plan() takes it from T_WC)")
            origins = viewpoint_S[:, None, :] if ray_origins_S is None else ray_origins_S
            ray = points_S - origins.to(points_S.dtype)
            inputs = torch.cat([u, ray / ray.norm(dim=-1, keepdim=True).clamp_min(1e-6)], dim=-1)
        x = self.block0(self.point_in(inputs))
        x = self.block1(self.pool_mix(torch.cat([x, self._local_max(x, idx["xy"])], dim=-1)))
        feat = self.point_out(x)
        planes = [self.plane_unet(self._scatter_mean(feat, idx[k])) for k in PLANE_AXES]
        return Planes(*planes, viewpoint_S)

    # ------------------------------------------------------------------------------------------- decoder
    def point_features(self, planes: Planes, x_S: Tensor) -> Tensor:
        """psi(P, x) for queries (B, M, 3) in S -> (B, M, C)."""
        return plane_point_features(planes, x_S, self.config.workspace_size_m)

    def decode(self, planes: Planes, x_S: Tensor, psi: Tensor | None = None) -> Tensor:
        """Occupancy logits (B, M) at queries (B, M, 3) in S; psi may be passed if already computed."""
        if psi is None:
            psi = self.point_features(planes, x_S)
        h = self.dec_in(normalise_S(x_S, self.config.workspace_size_m))
        for fc_c, block in zip(self.dec_c, self.dec_blocks):
            h = block(h + fc_c(psi))
        return self.dec_out(F.relu(h)).squeeze(-1)

    def forward(self, points_S: Tensor, x_S: Tensor, viewpoint_S: Tensor | None = None,
                ray_origins_S: Tensor | None = None) -> Tensor:
        """Occupancy logits (B, M) of queries x_S (B, M, 3) given clouds points_S (B, N, 3) seen from viewpoint_S (and,
        for pooled clouds, each point's camera centre ray_origins_S (B, N, 3); see :meth:`encode`)."""
        return self.decode(self.encode(points_S, viewpoint_S, ray_origins_S), x_S)
