"""One camera description for every command: a YAML file read into :class:`CameraConfig` (no ROS, no simulator).

``sim_node`` (parameter ``camera_file``), ``python -m sim_bridge.sim.harness``, ``python -m sim_bridge.sim.benchmark``,
``ros2 run sim_bridge report`` and ``ros2 run bayesgrasp_ros cell`` (``--camera FILE``) read the same file; without
one they use the defaults below, which are the simulated camera of the VGN/GIGA protocol. The format (every key
optional; docs/camera.md; ``config/camera/default.yaml`` is the defaults written out):

=================  ===========================  =======================================================================
key                type                         meaning
=================  ===========================  =======================================================================
``width``          int > 0                      image columns (pixels)
``height``         int > 0                      image rows (pixels)
``K``              3x3 (3 rows or 9 numbers)    pinhole intrinsics (pixels), zero skew, last row ``[0, 0, 1]``
``fov_x_deg``      float in (0, 180)            instead of ``K``: horizontal field of view; square pixels, centred
``depth_encoding`` ``32FC1`` | ``16UC1``        REP 118: float metres, or uint16 millimetres (the depth is rounded to mm)
``near_m``         float > 0                    nearest valid depth (the renderer's near plane), metres
``far_m``          float > near_m               farthest reading; beyond it a pixel reads 0 (no return), metres
``noise``          mapping                      ``enabled`` (bool), ``sigma_m`` (>= 0: the correlated Gaussian field),
                                                ``gamma_shape`` (> 0: the frame-wide multiplicative Gamma(k, 1/k))
``pose``           mapping, one of the two      ``on_sphere: {radius_m, polar_rad, azimuth_rad}`` around the workspace's
                                                bottom centre (polar from the vertical), or ``pose_W: [x, y, z, qx, qy,
                                                qz, qw]`` (the optical frame in ``world``, metres, unit quaternion)
=================  ===========================  =======================================================================

A file with an unknown key, a wrong type or an out-of-range value raises :class:`CameraConfigError` naming the file,
the key and what was expected (a typo never passes silently as the default).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["CameraConfig", "CameraNoise", "CameraOnSphere", "CameraConfigError", "DEPTH_ENCODINGS",
           "load_camera_file", "camera_config_from_dict", "depth_as_encoded"]

DEPTH_ENCODINGS = ("32FC1", "16UC1")
MM_PER_M = 1000.0
QUATERNION_NORM_TOLERANCE = 0.01
"""pose_W's quaternion must have a norm within 1 +- this (a calibration's is unit to round-off); it is normalised."""
UNIT_TO_ROUND_OFF = 1e-9
"""A quaternion this close to unit is kept as written (normalising it again would change its last bits)."""
MAX_FOV_X_DEG = 180.0


class CameraConfigError(ValueError):
    """A camera description that cannot be used; the message names the source, the key and the reason."""


@dataclass(frozen=True)
class CameraNoise:
    """The "dex" depth noise (sim_bridge.sim.camera): Gamma(k, 1/k) per frame times depth, plus a correlated field."""

    enabled: bool = True
    sigma_m: float = 0.005
    """Standard deviation of the spatially correlated additive Gaussian field, metres."""
    gamma_shape: float = 1000.0
    """Shape k of the multiplicative Gamma(k, 1/k) (mean 1, relative std 1/sqrt(k))."""


@dataclass(frozen=True)
class CameraOnSphere:
    """A camera on a sphere around the workspace's bottom centre, looking at it (VGN's single side view)."""

    radius_m: float = 0.6
    polar_rad: float = math.pi / 3
    """From the vertical (0 = straight down)."""
    azimuth_rad: float = 0.0
    """About the workspace's z axis from its x axis."""


@dataclass(frozen=True)
class CameraConfig:
    """A depth camera: image size, intrinsics (pixels), encoding, depth range (metres), noise and pose."""

    width: int = 640
    height: int = 480
    fx: float = 540.0
    fy: float = 540.0
    cx: float = 320.0
    cy: float = 240.0
    depth_encoding: str = "32FC1"
    near_m: float = 0.1
    far_m: float = 2.0
    noise: CameraNoise = field(default_factory=CameraNoise)
    on_sphere: CameraOnSphere = field(default_factory=CameraOnSphere)
    pose_W: tuple[float, ...] | None = None
    """[x, y, z, qx, qy, qz, qw] of the optical frame in world; None: the pose is ``on_sphere``."""

    def __post_init__(self) -> None:
        _check(self, "<CameraConfig>")

    @property
    def K(self) -> np.ndarray:
        """The 3x3 intrinsic matrix (pixels)."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def to_dict(self) -> dict[str, Any]:
        """The YAML form (what :func:`camera_config_from_dict` reads back to an equal config)."""
        pose: dict[str, Any] = ({"pose_W": list(self.pose_W)} if self.pose_W is not None else
                                {"on_sphere": {f.name: getattr(self.on_sphere, f.name) for f in fields(CameraOnSphere)}})
        return {"width": self.width, "height": self.height, "K": self.K.tolist(),
                "depth_encoding": self.depth_encoding, "near_m": self.near_m, "far_m": self.far_m,
                "noise": {f.name: getattr(self.noise, f.name) for f in fields(CameraNoise)}, "pose": pose}


def _check(c: CameraConfig, source: str) -> None:
    def fail(key: str, why: str) -> None:
        raise CameraConfigError(f"{source}: {key}: {why}")

    for key in ("width", "height"):
        value = getattr(c, key)
        if isinstance(value, bool) or not isinstance(value, int) or value <= 0:
            fail(key, f"must be a positive integer (pixels), got {value!r}")
    for key in ("fx", "fy", "cx", "cy", "near_m", "far_m"):
        if not math.isfinite(getattr(c, key)):
            fail(key, f"must be finite, got {getattr(c, key)!r}")
    if c.fx <= 0 or c.fy <= 0:
        fail("K", f"focal lengths must be > 0, got fx {c.fx}, fy {c.fy}")
    if not (0.0 <= c.cx <= c.width and 0.0 <= c.cy <= c.height):
        fail("K", f"principal point ({c.cx}, {c.cy}) lies outside the {c.width}x{c.height} image")
    if c.depth_encoding not in DEPTH_ENCODINGS:
        fail("depth_encoding", f"must be one of {DEPTH_ENCODINGS}, got {c.depth_encoding!r}")
    if not c.near_m > 0:
        fail("near_m", f"must be > 0 (metres), got {c.near_m}")
    if not c.far_m > c.near_m:
        fail("far_m", f"must be greater than near_m {c.near_m} (metres), got {c.far_m}")
    if not (math.isfinite(c.noise.sigma_m) and c.noise.sigma_m >= 0):
        fail("noise.sigma_m", f"must be >= 0 (metres), got {c.noise.sigma_m}")
    if not (math.isfinite(c.noise.gamma_shape) and c.noise.gamma_shape > 0):
        fail("noise.gamma_shape", f"must be > 0, got {c.noise.gamma_shape}")
    s = c.on_sphere
    if not (math.isfinite(s.radius_m) and s.radius_m > 0):
        fail("pose.on_sphere.radius_m", f"must be > 0 (metres), got {s.radius_m}")
    if not 0.0 <= s.polar_rad <= math.pi:
        fail("pose.on_sphere.polar_rad", f"must lie in [0, pi] (from the vertical), got {s.polar_rad}")
    if not math.isfinite(s.azimuth_rad):
        fail("pose.on_sphere.azimuth_rad", f"must be finite, got {s.azimuth_rad}")
    if c.pose_W is not None:
        pose = np.asarray(c.pose_W, dtype=float)
        if pose.shape != (7,) or not np.isfinite(pose).all():
            fail("pose.pose_W", f"needs 7 finite numbers [x, y, z, qx, qy, qz, qw], got {list(c.pose_W)}")
        if abs(np.linalg.norm(pose[3:]) - 1.0) > QUATERNION_NORM_TOLERANCE:
            fail("pose.pose_W", f"the quaternion must be unit (norm {np.linalg.norm(pose[3:]):.4f})")


# ---------------------------------------------------------------------------------------------------- reading
def _number(value: Any, key: str, source: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise CameraConfigError(f"{source}: {key}: must be a number, got {value!r}")
    return float(value)


def _mapping(value: Any, key: str, allowed: tuple[str, ...], source: str) -> Mapping[str, Any]:
    if not isinstance(value, Mapping):
        raise CameraConfigError(f"{source}: {key}: must be a mapping with keys {allowed}, got {value!r}")
    unknown = sorted(set(value) - set(allowed))
    if unknown:
        raise CameraConfigError(f"{source}: {key}: unknown key(s) {unknown}; known: {list(allowed)}")
    return value


def _intrinsics(data: Mapping[str, Any], width: int, height: int, source: str) -> dict[str, float]:
    if "K" in data and "fov_x_deg" in data:
        raise CameraConfigError(f"{source}: give K or fov_x_deg, not both")
    if "fov_x_deg" in data:
        fov = _number(data["fov_x_deg"], "fov_x_deg", source)
        if not 0.0 < fov < MAX_FOV_X_DEG:
            raise CameraConfigError(f"{source}: fov_x_deg: must lie in (0, {MAX_FOV_X_DEG:.0f}) degrees, got {fov}")
        f = 0.5 * width / math.tan(math.radians(fov) / 2.0)
        return {"fx": f, "fy": f, "cx": width / 2.0, "cy": height / 2.0}
    if "K" not in data:
        return {}
    try:
        K = np.array([_number(v, "K", source) for v in np.asarray(data["K"], dtype=object).ravel()], dtype=float)
    except (TypeError, ValueError) as err:
        if isinstance(err, CameraConfigError):
            raise
        raise CameraConfigError(f"{source}: K: must be 3x3 numbers (3 rows or 9 numbers), got {data['K']!r}") from err
    if K.shape != (9,):
        raise CameraConfigError(f"{source}: K: must be 3x3 numbers (3 rows or 9 numbers), got {K.size} numbers")
    K = K.reshape(3, 3)
    if K[0, 1] != 0.0 or K[1, 0] != 0.0 or not np.allclose(K[2], [0.0, 0.0, 1.0]):
        raise CameraConfigError(f"{source}: K: must be [[fx, 0, cx], [0, fy, cy], [0, 0, 1]] (zero skew), got "
                                f"{K.tolist()}")
    return {"fx": K[0, 0], "fy": K[1, 1], "cx": K[0, 2], "cy": K[1, 2]}


TOP_KEYS = ("width", "height", "K", "fov_x_deg", "depth_encoding", "near_m", "far_m", "noise", "pose")


def camera_config_from_dict(data: Mapping[str, Any] | None, source: str = "<camera>") -> CameraConfig:
    """A camera description (the YAML's mapping; None or {} = the defaults) -> a validated :class:`CameraConfig`.

    Raises:
        CameraConfigError: an unknown key, a wrong type, an out-of-range value (the message says which and why).
    """
    data = _mapping({} if data is None else data, "the camera description", TOP_KEYS, source)
    d = CameraConfig()
    kwargs: dict[str, Any] = {}
    for key in ("width", "height"):
        if key in data:
            value = data[key]
            if isinstance(value, bool) or not isinstance(value, int):
                raise CameraConfigError(f"{source}: {key}: must be a positive integer (pixels), got {value!r}")
            kwargs[key] = value
    width, height = kwargs.get("width", d.width), kwargs.get("height", d.height)
    kwargs |= _intrinsics(data, width, height, source)
    if ("width" in data or "height" in data) and "K" not in data and "fov_x_deg" not in data:
        raise CameraConfigError(f"{source}: width/height given without K or fov_x_deg: the default K belongs to "
                                f"{d.width}x{d.height}")
    if "depth_encoding" in data:
        kwargs["depth_encoding"] = str(data["depth_encoding"])
    for key in ("near_m", "far_m"):
        if key in data:
            kwargs[key] = _number(data[key], key, source)
    if "noise" in data:
        noise = _mapping(data["noise"], "noise", tuple(f.name for f in fields(CameraNoise)), source)
        if "enabled" in noise and not isinstance(noise["enabled"], bool):
            raise CameraConfigError(f"{source}: noise.enabled: must be true or false, got {noise['enabled']!r}")
        kwargs["noise"] = CameraNoise(**{k: (v if k == "enabled" else _number(v, f"noise.{k}", source))
                                         for k, v in noise.items()})
    if "pose" in data:
        pose = _mapping(data["pose"], "pose", ("on_sphere", "pose_W"), source)
        if len(pose) != 1:
            raise CameraConfigError(f"{source}: pose: give exactly one of on_sphere or pose_W, got {sorted(pose)}")
        if "pose_W" in pose:
            values = pose["pose_W"]
            if not isinstance(values, (list, tuple)):
                raise CameraConfigError(f"{source}: pose.pose_W: must be a list [x, y, z, qx, qy, qz, qw], got "
                                        f"{values!r}")
            q = np.array([_number(v, "pose.pose_W", source) for v in values])
            if q.size == 7:  # other sizes: CameraConfig's check names them
                norm = float(np.linalg.norm(q[3:]))
                if abs(norm - 1.0) > QUATERNION_NORM_TOLERANCE:
                    raise CameraConfigError(f"{source}: pose.pose_W: the quaternion must be unit (norm {norm:.4f})")
                if abs(norm - 1.0) > UNIT_TO_ROUND_OFF:
                    q = np.r_[q[:3], q[3:] / norm]
            kwargs["pose_W"] = tuple(float(v) for v in q)
        else:
            sphere = _mapping(pose["on_sphere"], "pose.on_sphere", tuple(f.name for f in fields(CameraOnSphere)),
                              source)
            kwargs["on_sphere"] = CameraOnSphere(**{k: _number(v, f"pose.on_sphere.{k}", source)
                                                    for k, v in sphere.items()})
    try:
        return CameraConfig(**kwargs)
    except CameraConfigError as err:
        raise CameraConfigError(str(err).replace("<CameraConfig>", source, 1)) from None


def load_camera_file(path: str | Path) -> CameraConfig:
    """Read a camera YAML (module docstring). Raises :class:`CameraConfigError` for a missing, unreadable or bad file."""
    path = Path(path)
    try:
        import yaml
    except ImportError as err:  # PyYAML comes with every ROS 2 install; a bare core install may lack it
        raise CameraConfigError(f"{path}: reading a camera file needs PyYAML (pip install pyyaml)") from err
    try:
        text = path.read_text()
    except OSError as err:
        raise CameraConfigError(f"{path}: cannot read the camera file: {err.strerror or err}") from err
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as err:
        raise CameraConfigError(f"{path}: not valid YAML: {err}") from err
    return camera_config_from_dict(data, str(path))


def depth_as_encoded(depth_m: np.ndarray, encoding: str) -> np.ndarray:
    """Metric depth (H, W) as a consumer receives it in ``encoding``: unchanged (float32) for 32FC1, rounded to whole
    millimetres and saturated at 65.535 m for 16UC1 (as bayesgrasp_ros.conversions.depth_to_image sends it)."""
    if encoding == "32FC1":
        return np.asarray(depth_m, dtype=np.float32)
    if encoding == "16UC1":
        mm = np.where(np.isfinite(depth_m), np.round(depth_m * MM_PER_M), 0.0)
        return (np.clip(mm, 0, np.iinfo(np.uint16).max) / MM_PER_M).astype(np.float32)
    raise ValueError(f"unsupported depth encoding {encoding!r}; use one of {DEPTH_ENCODINGS}")
