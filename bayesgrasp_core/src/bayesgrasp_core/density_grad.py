r"""The grasp posterior's log density and its gradient in one pass, reverse mode written out (no autograd graph).

HMC and the MAP ascent evaluate :math:`\nabla_h \log \hat p(h)` of the seed paper's Eq. 4 for batches of 8-32
grasps, about 70 times per frame before the MAP (the prior's HMC on the occupancy term alone, then the ascent) and
100 more for the gHMC samples. At that size the cost is the number of operations, not their arithmetic, and
autograd adds its own per operation (recording the graph, then walking it). Here the forward pass is the networks'
own arithmetic (the same kernels in the same order, so the values equal
:meth:`~bayesgrasp_core.posterior.GraspPosterior.log_terms`' bit for bit), run on 2-D batches without the modules'
call overhead, and the backward pass is the chain rule of its few layer types, written out:

* a linear layer :math:`y = W a + b`: :math:`\bar a = W^\top \bar y`; a ReLU: :math:`\bar a = \bar y \,[a > 0]`;
* the occupancy decoder (Peng et al.'s ResNet blocks on :math:`\psi`): each block
  :math:`a' = z + W_1\,\mathrm{relu}(W_0\,\mathrm{relu}(z))` with :math:`z = a + W_c \psi + b_c`, so
  :math:`\bar z = \bar a' + W_0^\top([t > 0] \odot W_1^\top \bar a') [z > 0]` and :math:`\bar\psi \mathrel{+}= W_c^\top
  \bar z`;
* the planes' bilinear features :math:`\psi(x) = \sum_{p} c_p(u_p)`, :math:`u = x / s`: the gradient in the query
  of ``grid_sample`` (ATen's own ``grid_sampler_2d_backward``, the input's gradient left out), scattered back onto
  the axes each plane reads;
* the gripper grid :math:`p_j = x + a_j (s, -c, 0) + b_j (c, s, 0) + w_j e_z` for :math:`q = (c, s)`:
  :math:`\bar x = \sum_j \bar p_j`, :math:`\bar c = \sum_j (b_j \bar p_{j,x} - a_j \bar p_{j,y})`,
  :math:`\bar s = \sum_j (a_j \bar p_{j,x} + b_j \bar p_{j,y})`;
* the ensemble's fused heads (:mod:`bayesgrasp_core.fused_ensemble`): their stacked dense and block-diagonal layers;
* :math:`\frac{d}{dl} \log \sigma(l) = \sigma(-l)` for the prior's term.

The gradient equals autograd's to float rounding (tested; ``PlanConfig.analytic_gradients = False`` keeps autograd,
the reference). It covers the members the product ships (the gripper grid, without the occupancy, depth or view
channels, heads that fuse, one workspace size) and the three planes of one cloud at one resolution;
:meth:`PosteriorGradient.of` says where it does not apply and the caller keeps autograd there. Shapes: grasps h
(C, 5) = (x, y, z, cos, sin) in S (metres), positions x (C, 3); the backward helpers keep a batch axis B.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import Tensor
from torch.nn import functional as F

from bayesgrasp_core.fused_ensemble import FusedRatioHeads, fused_heads
from bayesgrasp_core.grasp_models import GraspModels
from bayesgrasp_core.models.convonet import ConvONet, Planes, plane_point_features, plane_uvs
from bayesgrasp_core.models.ratio import gripper_grid_points

__all__ = ["PosteriorGradient", "plane_features_backward", "heads_backward"]

_BILINEAR, _BORDER = 0, 1
"""grid_sample's interpolation and padding modes as ATen numbers them (``sample_plane`` uses bilinear, border)."""


def plane_features_backward(planes: Planes, x_S: Tensor, grad_psi: Tensor, workspace_size_m: float) -> Tensor:
    """The gradient in x_S (B, M, 3) of sum(grad_psi * psi(P, x_S)) for grad_psi (B, M, C): the backward pass of
    :func:`~bayesgrasp_core.models.convonet.plane_point_features` (one shape of plane)."""
    b = grad_psi.shape[0]
    grid = 2.0 * torch.cat(plane_uvs(x_S / workspace_size_m)).unsqueeze(1) - 1.0  # (3B, 1, M, 2)
    grad_out = grad_psi.transpose(1, 2).unsqueeze(2)  # (B, C, 1, M), the same for the three planes
    grad_out = grad_out.expand(3, -1, -1, -1) if b == 1 else grad_out.repeat(3, 1, 1, 1)
    _, grad_grid = torch.ops.aten.grid_sampler_2d_backward(grad_out, planes.stacked(), grid, _BILINEAR, _BORDER,
                                                           False, [False, True])
    g_xy, g_xz, g_yz = (2.0 / workspace_size_m * grad_grid.squeeze(1)).split(b)  # (B, M, 2) each
    return torch.stack([g_xy[..., 0] + g_xz[..., 0], g_xy[..., 1] + g_yz[..., 0], g_xz[..., 1] + g_yz[..., 1]], dim=-1)


def _relu_backward(grad: Tensor, pre_activation: Tensor) -> Tensor:
    """grad * [pre_activation > 0] in one kernel (what autograd runs for a ReLU)."""
    return torch.ops.aten.threshold_backward(grad, pre_activation, 0.0)


@dataclass
class _DecoderPass:
    """What the decoder's backward pass reads of its forward pass: each block's input z and inner pre-activation t,
    and the last hidden state (N, H) each."""

    blocks: list[tuple[Tensor, Tensor]]
    last: Tensor


class _Decoder:
    """ConvONet's decoder on 2-D batches: its own layers' arithmetic (``addmm(b, x, W^T)``, what ``F.linear`` runs),
    without the modules' call overhead, and the backward pass of the module docstring."""

    def __init__(self, occupancy: ConvONet) -> None:
        self.workspace_size_m = occupancy.config.workspace_size_m
        self.dec_in = (occupancy.dec_in.weight, occupancy.dec_in.bias)
        self.dec_c = [(layer.weight, layer.bias) for layer in occupancy.dec_c]
        self.blocks = [((b.fc0.weight, b.fc0.bias), (b.fc1.weight, b.fc1.bias)) for b in occupancy.dec_blocks]
        self.dec_out = (occupancy.dec_out.weight, occupancy.dec_out.bias)

    @staticmethod
    def _linear(x: Tensor, layer: tuple[Tensor, Tensor]) -> Tensor:
        return torch.addmm(layer[1], x, layer[0].t())

    def forward(self, x_S: Tensor, psi: Tensor) -> tuple[Tensor, _DecoderPass]:
        """Occupancy logits (N,) at x_S (N, 3) with point features psi (N, C), and the pass kept for backward."""
        a = self._linear(x_S / self.workspace_size_m, self.dec_in)
        kept = []
        for fc_c, (fc0, fc1) in zip(self.dec_c, self.blocks):
            z = a + self._linear(psi, fc_c)
            t = self._linear(F.relu(z), fc0)
            a = z + self._linear(F.relu(t), fc1)
            kept.append((z, t))
        return self._linear(F.relu(a), self.dec_out)[:, 0], _DecoderPass(kept, a)

    def backward(self, kept: _DecoderPass, grad_logit: Tensor) -> tuple[Tensor, Tensor]:
        """The gradients in x_S (N, 3) and psi (N, C) of sum(grad_logit * logits) (grad_logit (N,))."""
        g = _relu_backward(grad_logit[:, None] * self.dec_out[0], kept.last)
        grad_psi = None
        for (w_c, _), ((w0, _), (w1, _)), (z, t) in zip(reversed(self.dec_c), reversed(self.blocks),
                                                       reversed(kept.blocks)):
            g_t = _relu_backward(g.mm(w1), t)
            g = g + _relu_backward(g_t.mm(w0), z)
            g_psi = g.mm(w_c)
            grad_psi = g_psi if grad_psi is None else grad_psi + g_psi
        return g.mm(self.dec_in[0]) / self.workspace_size_m, grad_psi


def _heads(fused: FusedRatioHeads, crop: Tensor, point: Tensor) -> tuple[Tensor, list[Tensor]]:
    """FusedRatioHeads.log_ratio's arithmetic on crop (N, F), point (N, P): (N,) and every layer's pre-activation."""
    pre = []
    x = crop
    for i, (w, bias) in enumerate(fused.crop):
        x = torch.addmm(bias, F.relu(x) if i else x, w)
        pre.append(x)
    emb = F.relu(x) if fused.crop_relu_last else x
    x = torch.addmm(fused.head0_b, emb, fused.head0_emb) + point @ fused.head0_point
    pre.append(x)
    for w, bias in fused.head:
        x = torch.addmm(bias, F.relu(x), w)
        pre.append(x)
    return x[:, 0], pre


def heads_backward(fused: FusedRatioHeads, pre: list[Tensor], grad_out: Tensor) -> tuple[Tensor, Tensor]:
    """The gradients in crop (N, F) and point (N, P) of sum(grad_out * log r) (grad_out (N,))."""
    n_crop = len(fused.crop)
    g = grad_out[:, None]
    for k in range(len(fused.head) - 1, -1, -1):  # head layer k reads relu(pre[n_crop + k])
        g = _relu_backward(g @ fused.head[k][0].T, pre[n_crop + k])
    grad_point = g @ fused.head0_point.T
    g = g @ fused.head0_emb.T
    if fused.crop_relu_last:
        g = _relu_backward(g, pre[n_crop - 1])
    for i in range(n_crop - 1, 0, -1):  # crop layer i reads relu(pre[i - 1])
        g = _relu_backward(g @ fused.crop[i][0].T, pre[i - 1])
    return g @ fused.crop[0][0].T, grad_point


def _grid_backward(h: Tensor, offsets_E: Tensor, grad_points: Tensor) -> Tensor:
    """The gradient in h (M, 5) of sum(grad_points * gripper_grid_points(h, offsets_E)), grad_points (M, P, 3) (see
    the module docstring)."""
    a, across = offsets_E[:, 0], offsets_E[:, 1]
    gx, gy = grad_points[..., 0], grad_points[..., 1]
    grad_c = (gx * across - gy * a).sum(-1)
    grad_s = (gx * a + gy * across).sum(-1)
    return torch.cat([grad_points.sum(-2), grad_c[..., None], grad_s[..., None]], dim=-1)


class PosteriorGradient:
    """log p(o=1 | x, P) and log p^(h | S=1, o=1, P) of one observation with their gradients, without autograd."""

    def __init__(self, models: GraspModels, planes: Planes, fused: FusedRatioHeads | None) -> None:
        self.decoder = _Decoder(models.occupancy)
        self.planes = planes
        self.fused = fused
        self.workspace_size_m = models.occupancy.config.workspace_size_m
        self.table_height_m = models.ratio.members[0].config.table_height_m
        self.offsets_E = models.ratio.members[0]._offsets_E

    @classmethod
    def of(cls, models: GraspModels, planes: Planes) -> "PosteriorGradient | None":
        """The hand-written gradient for these models and the planes of one cloud, or None where they fall outside
        it; where only the ratio's members do, the prior's gradient is still hand-written (:attr:`covers_posterior`)."""
        if not planes.xy.shape == planes.xz.shape == planes.yz.shape or planes.xy.shape[0] != 1:
            return None
        configs = [m.config for m in models.ratio.members]
        ratio_fits = all(c == configs[0] for c in configs) and configs[0].crop_kind == "gripper" and not (
            configs[0].occupancy_inputs or configs[0].depth_inputs or configs[0].view_inputs) and (
            configs[0].workspace_size_m == models.occupancy.config.workspace_size_m)
        return cls(models, planes, fused_heads(models.ratio) if ratio_fits else None)

    @property
    def covers_posterior(self) -> bool:
        """Whether the ratio's members fit (else only :meth:`log_prior` is hand-written)."""
        return self.fused is not None

    def log_prior(self, x_S: Tensor) -> tuple[Tensor, Tensor]:
        """log p(o=1 | x, P) (C,) and its gradient (C, 3) at positions x_S (C, 3)."""
        with torch.no_grad():
            psi = plane_point_features(self.planes, x_S[None], self.workspace_size_m)
            logit, kept = self.decoder.forward(x_S, psi[0])
            grad_x, grad_psi = self.decoder.backward(kept, torch.sigmoid(-logit))
            grad_x = grad_x + plane_features_backward(self.planes, x_S[None], grad_psi[None], self.workspace_size_m)[0]
            return F.logsigmoid(logit), grad_x

    def log_posterior(self, h: Tensor) -> tuple[Tensor, Tensor]:
        """log r_ens(S=1 | h, P) + log p(o=1 | x, P) (C,) and its gradient (C, 5) at grasps h (C, 5) (needs
        :attr:`covers_posterior`)."""
        if self.fused is None:
            raise RuntimeError("these ratio members fall outside the hand-written gradient (PosteriorGradient.of)")
        with torch.no_grad():
            m = h.shape[0]
            x = h[:, :3]
            grid_S = gripper_grid_points(h[None], self.offsets_E.to(h.dtype))[0]  # (M * P, 3)
            queries = torch.cat([x, grid_S])[None]  # psi at both in one grid_sample (each query is independent)
            psi, crop = plane_point_features(self.planes, queries, self.workspace_size_m)[0].split([m, len(grid_S)])
            height = (h[:, 2:3] - self.table_height_m) / self.workspace_size_m
            log_r, pre = _heads(self.fused, crop.reshape(m, -1), torch.cat([psi, height], dim=-1))
            logit, kept = self.decoder.forward(x, psi)

            grad_crop, grad_point = heads_backward(self.fused, pre, torch.ones_like(log_r))
            grad_x, grad_psi = self.decoder.backward(kept, torch.sigmoid(-logit))
            grad_psi = torch.cat([grad_psi + grad_point[:, :-1], grad_crop.reshape(len(grid_S), -1)])
            grad_queries = plane_features_backward(self.planes, queries, grad_psi[None], self.workspace_size_m)[0]
            grad_x = grad_x + grad_queries[:m]
            grad_x[:, 2] += grad_point[:, -1] / self.workspace_size_m
            grad_h = _grid_backward(h, self.offsets_E.to(h.dtype), grad_queries[m:].reshape(m, -1, 3))
            grad_h[:, :3] += grad_x
            return log_r + F.logsigmoid(logit), grad_h
