r"""The likelihood-to-evidence ratio r_phi(S | h, o, P) with point-wise and rotated local features (Sec. III-B).

Inputs of one member, for a grasp :math:`h = (x, q)` and the frozen occupancy planes of P:

* :math:`\psi(P, x)` (C), the occupancy network's point-wise features;
* :math:`\Psi(P, h)`: a ``K x K`` crop of :math:`c_{xy}` centred at :math:`(x, y)`, side ``crop_size_m`` (the
  gripper's span), **rotated by q**: the crop's axes are the gripper's closing axis and its finger axis, so
  rotating the scene about z and q together leaves the crop unchanged (up to interpolation). Taken with
  ``affine_grid`` + ``grid_sample``, hence differentiable in x and q;
* or, with ``crop_kind = "gripper"``, :math:`\Psi_E(P, h)`: :math:`\psi` at a 3-D grid of points fixed in the
  gripper's frame (along the closing axis, across the fingers, and from just below the TCP up past the finger roots),
  so that the member sees the three planes (the height profile under the fingers' path), not the top view alone.
  The grid turns with q, differentiable in x and q; the features are only as rotation-invariant as the planes
  (c_xz and c_yz are projections along the axes of S, so, unlike the xy crop, this is not exactly equivariant);
* with ``occupancy_inputs`` (gripper grid only), also the occupancy network's own verdict at every grid point,
  :math:`p(o = 1 \mid p_j, P)` (its decoder on the same :math:`\psi`), one more channel per point. The decoder is
  trained on far more (occupancy) labels than the grasp trials give the ratio; with it the member reads "is there
  matter where the fingers and the palm will be" directly rather than re-learning the decoder from the grasp
  labels. The occupancy network is the member's own, bound with :meth:`RatioNet.bind_occupancy` (not part of its
  state: the ratio already reads that network's planes);
* the height of the TCP above the table, normalised;
* with ``view_inputs``, where the camera saw the scene from, in the gripper's frame: for the unit ray
  :math:`d = (x - c) / \lVert x - c \rVert` from the camera's optical centre c (``Planes.viewpoint_S``) to the TCP,
  :math:`(d \cdot a)^2, (d \cdot b)^2, d_z` with a the closing axis and b the axis across the fingers (squares: the
  jaw is symmetric, q and -q are one grasp). Closing *along* the view puts the far finger down where the camera saw
  nothing, and the executed MAPs fail most there (docs/training.md, "The view as an input"); measured, these inputs
  add nothing beyond what view-aware planes (``ConvONetConfig.view_inputs``) already give the member;
* with ``depth_inputs`` (gripper grid only), what the camera saw at every grid point: the depth frame's projective
  signed distance :math:`b(p_j) \in [-1, 1]` (:mod:`bayesgrasp_core.models.depth_view`; -1 seen empty, +1 hidden
  behind what the camera saw), one more channel per point after the occupancy's. The object cloud cannot say
  whether the space where a finger comes down was seen empty or lay in an object's shadow; the frame can.

A two-layer MLP embeds the (aligned) crop, another maps everything to two logits :math:`f_0, f_1`; member output
:math:`\log r(S = s \mid h, P) = f_s(h, P)`.

Training (neural ratio estimation, Hermans et al. 2020, with P as context): joint samples :math:`(h_i, S_i, P_i)`
from the simulated trials (label 1) against marginal samples :math:`(h_i, S_j, P_i)` with :math:`S_j` the outcome
of another trial of the *same scene* (label 0, the in-batch marginal, S rolled within each scene's trials); binary
cross-entropy. At the optimum :math:`f_S = \log p(S \mid h, P) / p(S \mid P)`.

Ensemble: 6 members trained from different seeds; the ensemble's log ratio is the **mean of the members' log
ratios** (a geometric mean of ratios, which smooths the posterior as the paper intends).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import torch
from torch import Tensor, nn
from torch.nn import functional as F

from bayesgrasp_core.models.convonet import ConvONet, Planes, plane_point_features
from bayesgrasp_core.models.depth_view import DEPTH_STRIDE, DEPTH_TRUNCATION_M, behind_surface

__all__ = ["RatioConfig", "RatioNet", "RatioEnsemble", "rotated_crop", "gripper_grid_offsets", "gripper_grid_points",
           "gripper_grid_crop", "view_features", "nre_loss_within_scene", "VIEW_INPUTS"]

CROP_KINDS = ("xy", "gripper")
VIEW_INPUTS = 3
"""(d . a)^2, (d . b)^2 and d_z of the viewing ray d (see the module docstring)."""


@dataclass
class RatioConfig:
    """Sizes of one ratio member."""

    feature_dim: int = 16
    """C of the occupancy planes (must match the encoder)."""
    crop_size_m: float = 0.10
    """Side of the square crop (the Franka hand spans 8 cm open plus its fingers)."""
    crop_cells: int = 8
    """K, samples per side of the crop."""
    hidden_dim: int = 64
    """Width of the head."""
    workspace_size_m: float = 0.30
    table_height_m: float = 0.05
    crop_kind: str = "xy"
    """"xy": the rotated crop of c_xy (crop_size_m, crop_cells); "gripper": psi on the gripper-frame grid below."""
    gripper_cells: tuple[int, int, int] = (9, 3, 5)
    """Grid points along the closing axis, across the fingers, and in height."""
    gripper_half_span_m: tuple[float, float] = (0.06, 0.015)
    """Half extent of the grid along the closing axis (8 cm open jaw plus the fingers) and across the fingers."""
    gripper_height_range_m: tuple[float, float] = (-0.01, 0.07)
    """Heights of the grid above the TCP: from below the fingertips to above the finger roots (5 cm fingers)."""
    occupancy_inputs: bool = False
    """Also feed the occupancy network's probability at every gripper-grid point (crop_kind "gripper" only)."""
    view_inputs: bool = False
    """Also feed the viewing ray in the gripper's frame (needs ``Planes.viewpoint_S``; see the module docstring)."""
    depth_inputs: bool = False
    """Also feed the depth frame's signed distance b(p) at every gripper-grid point (crop_kind "gripper" only; needs
    ``Planes.depth``; see the module docstring)."""
    depth_stride: int = DEPTH_STRIDE
    """Subsampling of the depth frame the members read (:func:`bayesgrasp_core.models.depth_view.depth_view_of`)."""
    depth_truncation_m: float = DEPTH_TRUNCATION_M
    """tau of b(p), metres."""

    def __post_init__(self) -> None:
        if self.crop_kind not in CROP_KINDS:
            raise ValueError(f"crop_kind {self.crop_kind!r}: expected one of {CROP_KINDS}")
        # configs read back from JSON carry lists
        self.gripper_cells = tuple(int(n) for n in self.gripper_cells)
        self.gripper_half_span_m = tuple(float(x) for x in self.gripper_half_span_m)
        self.gripper_height_range_m = tuple(float(x) for x in self.gripper_height_range_m)
        if len(self.gripper_cells) != 3 or min(self.gripper_cells) < 1:
            raise ValueError(f"gripper_cells {self.gripper_cells}: expected three counts >= 1")
        if self.occupancy_inputs and self.crop_kind != "gripper":
            raise ValueError("occupancy_inputs needs crop_kind 'gripper' (the occupancy is read on the gripper grid)")
        if self.depth_inputs and self.crop_kind != "gripper":
            raise ValueError("depth_inputs needs crop_kind 'gripper' (the depth is read on the gripper grid)")
        if self.depth_stride < 1 or not self.depth_truncation_m > 0.0:
            raise ValueError(f"depth_stride must be >= 1 and depth_truncation_m > 0, got {self.depth_stride}, "
                             f"{self.depth_truncation_m}")

    def grid_channels(self) -> int:
        """Inputs per gripper-grid point: the C features, the occupancy's and the depth's (if any)."""
        return self.feature_dim + int(self.occupancy_inputs) + int(self.depth_inputs)

    def crop_inputs(self) -> int:
        """Number of inputs of the crop embedding."""
        if self.crop_kind == "gripper":
            return self.grid_channels() * math.prod(self.gripper_cells)
        return self.feature_dim * self.crop_cells * self.crop_cells

    def point_inputs(self) -> int:
        """Number of per-grasp inputs beside the crop embedding: psi, the height, and the view's (if any)."""
        return self.feature_dim + 1 + (VIEW_INPUTS if self.view_inputs else 0)

    def to_dict(self) -> dict:
        return asdict(self)


def rotated_crop(plane_xy: Tensor, x_S: Tensor, q: Tensor, size_m: float, cells: int, workspace_size_m: float) -> Tensor:
    """Crops of c_xy (B, C, R, R) at grasps x_S (B, M, 3), q (B, M, 2) -> (B * M, C, K, K).

    Crop coordinates (a, b) in [-1, 1]^2 map to x_S[:2] + (size / 2) (a (cos t, sin t) + b (-sin t, cos t)) for
    q = (cos t, sin t): the crop is centred at the grasp and rotates with it (the closing axis (sin t, -cos t) is
    the crop's -b axis), so rotating the scene and q together about z leaves it unchanged.
    """
    b, m, _ = x_S.shape
    c, s = q[..., 0], q[..., 1]
    half = 0.5 * size_m / workspace_size_m * 2.0  # half side in grid units ([-1, 1] spans the workspace)
    centre = 2.0 * x_S[..., :2] / workspace_size_m - 1.0  # (B, M, 2) in grid units
    # theta maps output (a, b, 1) -> input grid (x, y): [[c, -s, cx], [s, c, cy]] * half
    theta = torch.stack([
        torch.stack([half * c, -half * s, centre[..., 0]], dim=-1),
        torch.stack([half * s, half * c, centre[..., 1]], dim=-1),
    ], dim=-2).reshape(b * m, 2, 3)
    grid = F.affine_grid(theta, (b * m, 1, cells, cells), align_corners=False)
    planes = plane_xy.repeat_interleave(m, dim=0)
    return F.grid_sample(planes, grid, mode="bilinear", padding_mode="zeros", align_corners=False)


def gripper_grid_offsets(cfg: RatioConfig) -> Tensor:
    """The grid in the gripper's frame, (P, 3) = (along the closing axis, across the fingers, height above TCP), m."""
    (n_close, n_across, n_up), (half_close, half_across) = cfg.gripper_cells, cfg.gripper_half_span_m
    a = torch.linspace(-half_close, half_close, n_close)
    b = torch.linspace(-half_across, half_across, n_across) if n_across > 1 else torch.zeros(1)
    w = torch.linspace(*cfg.gripper_height_range_m, n_up)
    return torch.stack(torch.meshgrid(a, b, w, indexing="ij"), dim=-1).reshape(-1, 3)


def gripper_grid_points(h: Tensor, offsets_E: Tensor) -> Tensor:
    """The gripper-frame grid offsets_E (P, 3) of grasps h (B, M, 5) in S: (B, M * P, 3), metres.

    For q = (cos t, sin t) the closing axis is (sin t, -cos t), across the fingers (cos t, sin t), up is z of S.
    """
    b = h.shape[0]
    c, s = h[..., 3:4], h[..., 4:5]  # (B, M, 1)
    a, across, up = offsets_E[:, 0], offsets_E[:, 1], offsets_E[:, 2]  # (P,)
    px = h[..., 0:1] + a * s + across * c
    py = h[..., 1:2] - a * c + across * s
    pz = h[..., 2:3] + up
    return torch.stack([px, py, pz.expand_as(px)], dim=-1).reshape(b, -1, 3)


def view_features(viewpoint_S: Tensor, h: Tensor) -> Tensor:
    """The viewing ray of grasps h (B, M, 5) from the cameras at viewpoint_S (B, 3) in S, in each gripper's frame:
    (B, M, 3) = ((d . a)^2, (d . b)^2, d_z) for the unit ray d from the camera to the TCP, a = (sin t, -cos t, 0) the
    closing axis and b = (cos t, sin t, 0) across the fingers."""
    ray = h[..., :3] - viewpoint_S[:, None, :].to(h.dtype)
    d = ray / ray.norm(dim=-1, keepdim=True).clamp_min(1e-6)
    c, s = h[..., 3], h[..., 4]
    along = d[..., 0] * s - d[..., 1] * c
    across = d[..., 0] * c + d[..., 1] * s
    return torch.stack([along * along, across * across, d[..., 2]], dim=-1)


def gripper_grid_crop(planes: Planes, h: Tensor, offsets_E: Tensor, workspace_size_m: float,
                      occupancy: "ConvONet | None" = None, depth_truncation_m: float | None = None) -> Tensor:
    """psi at the gripper-frame grid offsets_E (P, 3) of grasps h (B, M, 5) -> (B * M, P, C); with occupancy (the
    network whose planes these are), its probability p(o = 1 | p, P) at each point as the next channel; with
    depth_truncation_m, the depth frame's b(p) (``planes.depth``, :func:`behind_surface`) as the last."""
    b, m, _ = h.shape
    points_S = gripper_grid_points(h, offsets_E)  # (B, M * P, 3)
    channels = [plane_point_features(planes, points_S, workspace_size_m)]
    if occupancy is not None:
        channels.append(torch.sigmoid(occupancy.decode(planes, points_S, channels[0]))[..., None])
    if depth_truncation_m is not None:
        if planes.depth is None:
            raise ValueError("this ratio member reads the depth frame (depth_inputs): the planes need their depth "
                             "(Planes.with_depth; plan() sets it from the frame)")
        channels.append(behind_surface(planes.depth, points_S, depth_truncation_m)[..., None])
    return torch.cat(channels, dim=-1).reshape(b * m, offsets_E.shape[0], -1)


class RatioNet(nn.Module):
    """One ratio member: (planes, psi, h) -> logits (B, M, 2) for S = 0, 1."""

    def __init__(self, config: RatioConfig | None = None) -> None:
        super().__init__()
        self.config = cfg = config if config is not None else RatioConfig()
        c, hdim = cfg.feature_dim, cfg.hidden_dim
        self._offsets_E = gripper_grid_offsets(cfg) if cfg.crop_kind == "gripper" else None
        self._occupancy: tuple[ConvONet, ...] = ()  # a tuple keeps the network out of this member's modules and state
        # The crop is already centred on the grasp and aligned with it, so a dense layer over its cells serves; it
        # is also ~10x cheaper than convolutions when six members run vectorised inside HMC (measured).
        self.crop_net = nn.Sequential(nn.Flatten(), nn.Linear(cfg.crop_inputs(), hdim), nn.ReLU(), nn.Linear(hdim, hdim), nn.ReLU())
        self.head = nn.Sequential(
            nn.Linear(hdim + cfg.point_inputs(), hdim), nn.ReLU(), nn.Linear(hdim, hdim), nn.ReLU(), nn.Linear(hdim, 2))

    def bind_occupancy(self, occupancy: ConvONet) -> None:
        """The occupancy network whose decoder ``occupancy_inputs`` reads (the one whose planes the member sees)."""
        self._occupancy = (occupancy,)

    def features(self, planes: Planes, psi: Tensor, h: Tensor) -> tuple[Tensor, Tensor]:
        """The member-independent inputs: crops (B * M, C, K, K), or (B * M, P, ``config.grid_channels()``) on the
        gripper grid, and the point features + height [+ view] (B, M, ``config.point_inputs()``)."""
        cfg = self.config
        if self._offsets_E is not None:
            occupancy = None
            if cfg.occupancy_inputs:
                if not self._occupancy:
                    raise RuntimeError("this ratio member reads occupancy (occupancy_inputs): bind its occupancy "
                                       "network first (RatioNet.bind_occupancy; GraspModels does it)")
                occupancy = self._occupancy[0]
            crop = gripper_grid_crop(planes, h, self._offsets_E.to(h.dtype), cfg.workspace_size_m, occupancy,
                                     cfg.depth_truncation_m if cfg.depth_inputs else None)
        else:
            crop = rotated_crop(planes.xy, h[..., :3], h[..., 3:], cfg.crop_size_m, cfg.crop_cells, cfg.workspace_size_m)
        height = (h[..., 2:3] - cfg.table_height_m) / cfg.workspace_size_m
        if not cfg.view_inputs:
            return crop, torch.cat([psi, height], dim=-1)
        if planes.viewpoint_S is None:
            raise ValueError("this ratio member reads the view (view_inputs): the planes need their viewpoint_S "
                             "(Planes.seen_from; plan() sets it from T_WC)")
        return crop, torch.cat([psi, height, view_features(planes.viewpoint_S, h)], dim=-1)

    def head_logits(self, crop: Tensor, point: Tensor) -> Tensor:
        """Logits (B, M, 2) from features() outputs."""
        return _head_forward(self.crop_net, self.head, crop, point)

    def forward(self, planes: Planes, psi: Tensor, h: Tensor) -> Tensor:
        """Logits (B, M, 2) for grasps h (B, M, 5) = (x, y, z, cos, sin) in S, psi (B, M, C) at their x."""
        return self.head_logits(*self.features(planes, psi, h))


def _head_forward(crop_net: nn.Module, head: nn.Module, crop: Tensor, point: Tensor) -> Tensor:
    b, m, _ = point.shape
    emb = crop_net(crop).reshape(b, m, -1)
    return head(torch.cat([emb, point], dim=-1))


class _HeadView(nn.Module):
    """A member's weight-dependent part, with the member's parameter names (for functional_call under vmap)."""

    def __init__(self, member: RatioNet) -> None:
        super().__init__()
        self.crop_net = member.crop_net
        self.head = member.head

    def forward(self, crop: Tensor, point: Tensor) -> Tensor:
        return _head_forward(self.crop_net, self.head, crop, point)


class RatioEnsemble(nn.Module):
    """Members averaged in log space: log r_ens(S | h, P) = mean_k log r_k(S | h, P).

    The crops are taken once for all members (they do not depend on the members' weights) and the members' heads
    run as one vectorised call (``torch.func.vmap`` over their stacked parameters), which is what makes the ensemble
    affordable inside HMC. The stacked copy is made on first use: the ensemble is for frozen inference.
    """

    def __init__(self, members: list[RatioNet]) -> None:
        super().__init__()
        if not members:
            raise ValueError("an ensemble needs at least one member")
        self.members = nn.ModuleList(members)
        self._stacked: tuple[dict, dict] | None = None

    def bind_occupancy(self, occupancy: ConvONet) -> None:
        """Bind every member to the occupancy network (see :meth:`RatioNet.bind_occupancy`)."""
        for member in self.members:
            member.bind_occupancy(occupancy)

    def _member_logits(self, planes: Planes, psi: Tensor, h: Tensor) -> Tensor:
        """Every member's logits, (K, B, M, 2)."""
        from torch.func import functional_call, stack_module_state, vmap

        crop, point = self.members[0].features(planes, psi, h)
        if self._stacked is None:
            params, buffers = stack_module_state(list(self.members))
            self._stacked = ({k: v.detach() for k, v in params.items()}, buffers)
        params, buffers = self._stacked
        view = _HeadView(self.members[0])
        return vmap(lambda p, b: functional_call(view, (p, b), (crop, point)))(params, buffers)

    def forward(self, planes: Planes, psi: Tensor, h: Tensor, success: int = 1) -> Tensor:
        """log r_ens(S = success | h, P), shape (B, M)."""
        return self._member_logits(planes, psi, h)[..., success].mean(dim=0)

    def member_log_ratios(self, planes: Planes, psi: Tensor, h: Tensor, success: int = 1) -> Tensor:
        """Each member's log r, shape (K, B, M)."""
        return self._member_logits(planes, psi, h)[..., success]

    def member_logits(self, planes: Planes, psi: Tensor, h: Tensor) -> Tensor:
        """Each member's (f_0, f_1) = (log r(S=0 | h, P), log r(S=1 | h, P)), shape (K, B, M, 2)."""
        return self._member_logits(planes, psi, h)


def nre_loss_within_scene(logits: Tensor, success: Tensor) -> Tensor:
    """NRE loss for logits (B, M, 2) of M trials per scene with outcomes success (B, M) in {0, 1}.

    Joint pairs use each trial's own outcome; marginal pairs take the outcome of the next trial of the same scene
    (rolled along M). Returns the mean binary cross-entropy of both.
    """
    s = success.long()
    s_marginal = torch.roll(s, shifts=1, dims=1)
    f_joint = logits.gather(-1, s[..., None]).squeeze(-1)
    f_marginal = logits.gather(-1, s_marginal[..., None]).squeeze(-1)
    return F.softplus(-f_joint).mean() + F.softplus(f_marginal).mean()

