"""Bounds on every field of a RequestGrasp request (infer_node's ``max_num_samples``, ``max_candidates_limit``,
``max_timeout_s`` parameters): a request beyond them is answered at once, ``success = false`` with the limit named,
instead of running (``num_samples = 4294967295`` used to hang the node and eat its memory)."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["RequestLimits", "check_frame_age", "check_request"]

_NS_PER_S = 1_000_000_000


@dataclass(frozen=True)
class RequestLimits:
    """The largest request infer_node takes (each one a ROS parameter of the same name)."""

    max_num_samples: int = 4096
    """Posterior samples per request (the default request asks 320; 4096 take ~6 s here)."""
    max_candidates_limit: int = 100
    """Candidates per answer."""
    max_timeout_s: float = 60.0
    """Wait for a frame + inference, seconds."""

    def __post_init__(self) -> None:
        for name in ("max_num_samples", "max_candidates_limit", "max_timeout_s"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")


def check_request(num_samples: int, max_candidates: int, timeout_sec: int, timeout_nanosec: int,
                  limits: RequestLimits) -> str | None:
    """The reason a request is refused, or None when every field is within its bound (0 means the default)."""
    if num_samples > limits.max_num_samples:
        return f"invalid request: num_samples {num_samples} is beyond max_num_samples = {limits.max_num_samples}"
    if max_candidates > limits.max_candidates_limit:
        return (f"invalid request: max_candidates {max_candidates} is beyond max_candidates_limit = "
                f"{limits.max_candidates_limit}")
    if timeout_sec < 0 or not 0 <= timeout_nanosec < _NS_PER_S:
        return f"invalid request: negative or malformed timeout (sec {timeout_sec}, nanosec {timeout_nanosec})"
    timeout_s = timeout_sec + timeout_nanosec / _NS_PER_S
    if timeout_s > limits.max_timeout_s:
        return f"invalid request: timeout {timeout_s:.3f} s is beyond max_timeout_s = {limits.max_timeout_s} s"
    return None


def check_frame_age(sec: int, nanosec: int) -> str | None:
    """The reason a request's max_frame_age is refused (negative or malformed), or None."""
    if sec < 0 or not 0 <= nanosec < _NS_PER_S:
        return f"invalid request: negative or malformed max_frame_age (sec {sec}, nanosec {nanosec})"
    return None
