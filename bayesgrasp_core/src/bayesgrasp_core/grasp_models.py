"""The trained parts of the grasp posterior and their weight files: the depth segmentation U-Net
(:class:`Segmenter`), and :class:`GraspModels` (segmenter, occupancy network, ratio ensemble), saved and loaded as
safetensors with a JSON of their configs (nothing is unpickled) and fingerprinted (sha256 of every weight and
config) so that a results directory can refuse to resume with other weights.

The segmenter is the product's segmentation U-Net: depth (B, H, W) in metres, fed as (z - offset) / scale with a
validity channel at a reduced resolution, logits upsampled back bilinearly, p(object) > threshold the mask. The
posterior these parts define is :mod:`bayesgrasp_core.posterior`'s (paper Eqs. 3-4).
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
from torch import Tensor, nn
from torch.nn import functional as F

from bayesgrasp_core.models.convonet import ConvONet, ConvONetConfig
from bayesgrasp_core.models.depth_view import DEPTH_STRIDE, DEPTH_TRUNCATION_M, DepthView, depth_view_of
from bayesgrasp_core.models.ratio import RatioConfig, RatioEnsemble, RatioNet
from bayesgrasp_core.models.unet import UNet2d

__all__ = ["DEFAULT_WEIGHTS_DIR", "DIGEST_OMITS_DEFAULTS", "GraspModels", "Segmenter", "SegmenterConfig",
           "WeightsError"]

DEFAULT_WEIGHTS_DIR = Path(__file__).parent / "weights" / "default"


class WeightsError(RuntimeError):
    """Missing, unreadable or inconsistent weight files (the message says which file and why)."""


@dataclass
class SegmenterConfig:
    """The depth segmentation U-Net, run at a reduced resolution."""

    downsample: int = 4
    """Input is depth[::d, ::d] (640x480 -> 160x120); logits are upsampled back bilinearly."""
    base: int = 8
    depth: int = 3
    depth_offset_m: float = 0.6
    """Depth is fed as (z - offset) / scale with a validity channel."""
    depth_scale_m: float = 0.3
    threshold: float = 0.5


class Segmenter(nn.Module):
    """Depth (B, H, W) metres -> object logits (B, H, W)."""

    def __init__(self, config: SegmenterConfig | None = None) -> None:
        super().__init__()
        self.config = cfg = config if config is not None else SegmenterConfig()
        self.net = UNet2d(2, 1, base=cfg.base, depth=cfg.depth)

    def inputs(self, depth_m: Tensor) -> Tensor:
        """(B, H, W) depth -> (B, 2, H/d, W/d) network input (normalised depth, validity)."""
        cfg = self.config
        d = depth_m[:, :: cfg.downsample, :: cfg.downsample]
        valid = (torch.isfinite(d) & (d > 0)).to(d.dtype)
        z = torch.where(valid > 0, (torch.nan_to_num(d) - cfg.depth_offset_m) / cfg.depth_scale_m, torch.zeros_like(d))
        return torch.stack([z, valid], dim=1)

    def forward(self, depth_m: Tensor) -> Tensor:
        logits = self.net(self.inputs(depth_m))
        return F.interpolate(logits, size=depth_m.shape[-2:], mode="bilinear", align_corners=False).squeeze(1)

    @torch.no_grad()
    def mask(self, depth_m: np.ndarray) -> np.ndarray:
        """(H, W) depth -> (H, W) bool object mask (no-reading pixels are never objects)."""
        d = torch.from_numpy(np.ascontiguousarray(depth_m, dtype=np.float32))[None]
        prob = torch.sigmoid(self(d))[0].numpy()
        return (prob > self.config.threshold) & np.isfinite(depth_m) & (depth_m > 0)


DIGEST_OMITS_DEFAULTS = {("view_inputs", False), ("depth_inputs", False), ("depth_stride", DEPTH_STRIDE),
                         ("depth_truncation_m", DEPTH_TRUNCATION_M)}
"""Config fields added after weights shipped: left out of the fingerprint at their default (old weights keep theirs)."""


@dataclass
class GraspModels:
    """The trained parts: segmenter, occupancy network, ratio ensemble (all in eval mode, no gradients)."""

    segmenter: Segmenter
    occupancy: ConvONet
    ratio: RatioEnsemble

    def __post_init__(self) -> None:
        self.ratio.bind_occupancy(self.occupancy)  # members with occupancy_inputs read its decoder
        for m in (self.segmenter, self.occupancy, self.ratio):
            m.eval()
            for p in m.parameters():
                p.requires_grad_(False)

    @property
    def reads_view(self) -> bool:
        """Whether planning needs the cloud's viewpoint (an occupancy network or members with ``view_inputs``)."""
        return self.occupancy.config.view_inputs or any(m.config.view_inputs for m in self.ratio.members)

    @property
    def reads_depth(self) -> bool:
        """Whether planning needs the depth frame the cloud came from (members with ``depth_inputs``)."""
        return any(m.config.depth_inputs for m in self.ratio.members)

    def depth_view(self, depth_m: np.ndarray, K: np.ndarray, T_WC: np.ndarray, T_WS: np.ndarray) -> DepthView | None:
        """The frame as the members read it (:func:`~bayesgrasp_core.models.depth_view.depth_view_of` at their
        stride), or None when no member reads it."""
        if not self.reads_depth:
            return None
        return depth_view_of(depth_m, K, T_WC, T_WS, self.ratio.members[0].config.depth_stride)

    def fingerprint(self) -> str:
        """sha256 (hex) of every weight and config: the same files give the same value wherever they lie, so a
        results directory can refuse to resume with other weights."""
        import hashlib

        digest = hashlib.sha256()
        parts = [("segmenter", self.segmenter), ("occupancy", self.occupancy),
                 *((f"ratio_{k}", m) for k, m in enumerate(self.ratio.members))]
        for name, module in parts:
            config = {k: v for k, v in asdict(module.config).items() if (k, v) not in DIGEST_OMITS_DEFAULTS}
            digest.update(json.dumps([name, config], sort_keys=True).encode())
            for key, tensor in sorted(module.state_dict().items()):
                digest.update(key.encode())
                digest.update(tensor.detach().cpu().contiguous().numpy().tobytes())
        return digest.hexdigest()

    def save(self, directory: Path) -> None:
        """Write safetensors + a JSON of the configs into directory."""
        from safetensors.torch import save_file

        directory.mkdir(parents=True, exist_ok=True)
        save_file(self.segmenter.state_dict(), str(directory / "segmenter.safetensors"))
        save_file(self.occupancy.state_dict(), str(directory / "occupancy.safetensors"))
        for k, m in enumerate(self.ratio.members):
            save_file(m.state_dict(), str(directory / f"ratio_{k}.safetensors"))
        configs = {"segmenter": asdict(self.segmenter.config), "occupancy": asdict(self.occupancy.config),
                   "ratio": asdict(self.ratio.members[0].config), "ratio_members": len(self.ratio.members)}
        (directory / "configs.json").write_text(json.dumps(configs, indent=2))

    @classmethod
    def load(cls, directory: Path | str = DEFAULT_WEIGHTS_DIR) -> "GraspModels":
        """Load from a directory written by :meth:`save` (safetensors only: nothing is unpickled).

        Raises:
            WeightsError: a missing or corrupt file, or weights that do not fit the configs.
        """
        from safetensors.torch import load_file

        directory = Path(directory)
        cfg_path = directory / "configs.json"
        try:
            configs = json.loads(cfg_path.read_text())
        except FileNotFoundError as err:
            raise WeightsError(f"no {cfg_path}: not a bayesgrasp weights directory") from err
        except json.JSONDecodeError as err:
            raise WeightsError(f"{cfg_path} is not valid JSON: {err}") from err

        def state(name: str) -> dict[str, Tensor]:
            path = directory / name
            if not path.is_file():
                raise WeightsError(f"missing weight file {path}")
            try:
                return load_file(str(path))
            except Exception as err:  # safetensors raises its own error types for corrupt headers
                raise WeightsError(f"cannot read {path}: {err}") from err

        try:
            seg = Segmenter(SegmenterConfig(**configs["segmenter"]))
            seg.load_state_dict(state("segmenter.safetensors"))
            occ = ConvONet(ConvONetConfig(**configs["occupancy"]))
            occ.load_state_dict(state("occupancy.safetensors"))
            members = []
            for k in range(int(configs["ratio_members"])):
                m = RatioNet(RatioConfig(**configs["ratio"]))
                m.load_state_dict(state(f"ratio_{k}.safetensors"))
                members.append(m)
        except (KeyError, TypeError, RuntimeError) as err:
            if isinstance(err, WeightsError):
                raise
            raise WeightsError(f"weights in {directory} do not match their configs: {err}") from err
        return cls(seg, occ, RatioEnsemble(members))
