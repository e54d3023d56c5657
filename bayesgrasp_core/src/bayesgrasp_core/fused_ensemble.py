r"""The ratio ensemble's heads as one fused batched MLP: the same maths as :class:`RatioEnsemble`, fewer kernel calls.

:class:`bayesgrasp_core.models.ratio.RatioEnsemble` runs its K members' heads through ``torch.func.vmap`` over
``functional_call``; inside HMC and the MAP ascent (batches of 8-32 grasps) the per-call overhead of that dispatch
is most of the cost. Here the members' ``Linear`` layers are stacked once into tensors and evaluated with a single
matmul per layer for all members:

* the first layer of the crop embedding sees the **same** crop for every member, so it is one dense product
  ``crop (N, F) @ W (F, K * H)``;
* the head's first layer sees ``[embedding_k, point]``; its weight is split into the embedding part (a batched
  product per member) and the point part (again one dense product shared by the members);
* later layers are ``einsum("nki,koi->nko")``; only the logit of S = 1 is computed at the output.

The result equals ``RatioEnsemble.forward(planes, psi, h, success=1)`` to float rounding (tested). The fused form
is built only when every member is exactly ``crop_net = Sequential(Flatten, Linear, ReLU, ...)`` and ``head =
Sequential(Linear, ReLU, ..., Linear)`` with identical shapes; :func:`fused_heads` returns None otherwise and the
caller keeps the module. Weights are read once and cached per ensemble (frozen inference only: the ensemble's
parameters must not change afterwards, as for its own stacked copy).
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass

import torch
from torch import Tensor, nn
from torch.nn import functional as F

from bayesgrasp_core.models.convonet import Planes
from bayesgrasp_core.models.ratio import RatioEnsemble

__all__ = ["FusedRatioHeads", "fused_heads"]

_CACHE: "weakref.WeakKeyDictionary[RatioEnsemble, FusedRatioHeads | None]" = weakref.WeakKeyDictionary()


def _linears(seq: nn.Module, leading_flatten: bool) -> list[nn.Linear] | None:
    """The Linear layers of Sequential(Flatten?, Linear, ReLU, ..., Linear[, ReLU]) or None for any other shape."""
    if not isinstance(seq, nn.Sequential):
        return None
    layers = list(seq)
    if leading_flatten:
        if not layers or not isinstance(layers[0], nn.Flatten):
            return None
        layers = layers[1:]
    linears = []
    for k, layer in enumerate(layers):
        if k % 2 == 0 and isinstance(layer, nn.Linear):
            linears.append(layer)
        elif k % 2 == 1 and isinstance(layer, nn.ReLU):
            continue
        else:
            return None
    return linears


@dataclass
class FusedRatioHeads:
    """K members as one MLP on the concatenated hidden states (N, K * H): ``crop`` layers (in, out) and biases (out,)
    to be applied as ``x @ w + b`` (the first one dense over the shared crop, the others block-diagonal), the head's
    first layer split into its block-diagonal embedding part ``head0_emb`` and the dense point part ``head0_point``,
    and a last layer that already averages the members' logit of S = 1 (K * H, 1)."""

    crop: list[tuple[Tensor, Tensor]]
    crop_relu_last: bool
    head0_emb: Tensor
    head0_point: Tensor
    head0_b: Tensor
    head: list[tuple[Tensor, Tensor]]

    def log_ratio(self, crop: Tensor, point: Tensor) -> Tensor:
        """Mean over members of the logit of S = 1 for crops (B * M, C, K, K), point features (B, M, P) -> (B, M)."""
        b, m, p = point.shape
        x = crop.reshape(b * m, -1)
        for i, (w, bias) in enumerate(self.crop):
            x = torch.addmm(bias, F.relu(x) if i else x, w)
        emb = F.relu(x) if self.crop_relu_last else x
        x = torch.addmm(self.head0_b, emb, self.head0_emb) + point.reshape(b * m, p) @ self.head0_point
        for w, bias in self.head:
            x = torch.addmm(bias, F.relu(x), w)
        return x.reshape(b, m)


def _dense(weights: list[Tensor]) -> Tensor:
    """Members' weights (out, in) on one shared input -> (in, K * out)."""
    return torch.cat(weights, dim=0).T.contiguous()


def _block(weights: list[Tensor]) -> Tensor:
    """Members' weights (out, in), each on its own slice of the input -> block-diagonal (K * in, K * out)."""
    return torch.block_diag(*weights).T.contiguous()


def _build(ensemble: RatioEnsemble, success: int) -> FusedRatioHeads | None:
    crops, heads = [], []
    for member in ensemble.members:
        crop = _linears(getattr(member, "crop_net", None), leading_flatten=True)
        head = _linears(getattr(member, "head", None), leading_flatten=False)
        if not crop or not head or len(head) < 2:
            return None
        crops.append((crop, isinstance(list(member.crop_net)[-1], nn.ReLU)))
        heads.append(head)
    if len({(len(c), r) for c, r in crops}) != 1 or len({len(h) for h in heads}) != 1:
        return None
    try:
        k = len(heads)
        w = lambda layers: [layer.weight.detach() for layer in layers]  # noqa: E731
        b = lambda layers: torch.cat([layer.bias.detach() for layer in layers])  # noqa: E731
        crop_layers = []
        for i in range(len(crops[0][0])):
            layers = [c[0][i] for c in crops]
            crop_layers.append((_dense(w(layers)) if i == 0 else _block(w(layers)), b(layers)))
        emb_dim = crops[0][0][-1].out_features
        first = [h[0] for h in heads]
        head_layers = [(_block(w([h[i] for h in heads])), b([h[i] for h in heads])) for i in range(1, len(heads[0]) - 1)]
        last = [h[-1] for h in heads]
        w_last = torch.cat([layer.weight.detach()[success] for layer in last])[:, None] / k
        b_last = torch.stack([layer.bias.detach()[success] for layer in last]).mean()[None]
        head_layers.append((w_last, b_last))
        return FusedRatioHeads(crop_layers, crops[0][1], _block([x[:, :emb_dim] for x in w(first)]),
                               _dense([x[:, emb_dim:] for x in w(first)]), b(first), head_layers)
    except (RuntimeError, AttributeError, IndexError):  # members of different shapes, layers without bias
        return None


def fused_heads(ensemble: RatioEnsemble) -> FusedRatioHeads | None:
    """The fused heads of an ensemble (built on first use, cached), or None when its members do not fit."""
    if ensemble not in _CACHE:
        _CACHE[ensemble] = _build(ensemble, success=1)
    return _CACHE[ensemble]


def ensemble_log_ratio(ensemble: RatioEnsemble, planes: Planes, psi: Tensor, h: Tensor) -> Tensor:
    """log r_ens(S = 1 | h, P), (B, M), for grasps h (B, M, 5) with point features psi (B, M, C): fused when the
    ensemble fits, the ensemble's own forward otherwise."""
    fused = fused_heads(ensemble)
    if fused is None:
        return ensemble(planes, psi, h)
    crop, point = ensemble.members[0].features(planes, psi, h)
    return fused.log_ratio(crop, point)
