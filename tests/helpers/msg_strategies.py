"""Hypothesis strategies built from ROS 2 message definitions (the generated classes' ``SLOT_TYPES``): every field
gets values of its declared type, with the extremes Hypothesis favours (integer bounds, NaN, +-inf, empty and long
sequences, empty and odd strings, names the nodes know: encodings, frame ids).

* :func:`messages` draws whole messages of a class, every field random;
* :func:`mutations` takes a valid message and replaces one to three of its fields (anywhere in the nested tree)
  with random values of their type, which reaches the checks behind the first ones a fully random message fails;
* :func:`object_clouds`: PointCloud2 as infer_node's ``cloud_topic`` gets them (issue 15): random messages, mutations
  of a valid cloud, and valid layouts holding hostile points (NaN, inf, huge values, none at all);
* :func:`grasp_requests`: RequestGrasp requests with the fields issue 15 added (``max_frame_age``) at their extremes
  beside random ones;
* :func:`tf_sequences`: short sequences of /tf messages (issue 14: the TF buffer over /tf): known and odd frame
  names, self-parented frames, loops, translations that are NaN, infinite or huge, quaternions that are zero, NaN or
  not unit, stamps now, just before, far in the past, far in the future and at the integer extremes, in any order
  (non-monotonic per frame);
* :func:`trajectory_goals`, :func:`gripper_goals`, :func:`goals`: action goals (FollowJointTrajectory,
  GripperCommand, ExecuteGrasp): random ones, mutations of a valid one, and (arm) valid joint names with hostile
  timing and positions.
"""

from __future__ import annotations

import copy
import importlib

from hypothesis import strategies as st
from rosidl_parser import definition as d

__all__ = ["messages", "mutations", "for_slot", "object_clouds", "grasp_requests", "tf_sequences", "trajectory_goals",
           "gripper_goals", "goals"]

_INT_RANGES = {
    "int8": (-2**7, 2**7 - 1), "uint8": (0, 2**8 - 1), "int16": (-2**15, 2**15 - 1), "uint16": (0, 2**16 - 1),
    "int32": (-2**31, 2**31 - 1), "uint32": (0, 2**32 - 1), "int64": (-2**63, 2**63 - 1), "uint64": (0, 2**64 - 1),
    "char": (0, 255), "byte": (0, 255),
}
KNOWN_NAMES = ["", "32FC1", "16UC1", "mono8", "rgb8", "8UC1", "plumb_bob", "world", "workspace",
               "camera_depth_optical_frame", "panda_joint1", "panda_joint7", "panda_finger_joint1", "x", "y", "z",
               "packed", "pile", "test", "train", "a" * 300, "\u00e9\u4e2d/..//\x01"]
MAX_SEQUENCE = 6
"""Elements of a sequence of messages or numbers (byte sequences: up to MAX_BYTES)."""
MAX_BYTES = 4096


def _basic(typename: str) -> st.SearchStrategy:
    if typename == "boolean":
        return st.booleans()
    if typename == "octet":
        return st.binary(min_size=1, max_size=1)
    if typename in _INT_RANGES:
        lo, hi = _INT_RANGES[typename]
        return st.integers(lo, hi)
    if typename == "float":
        return st.floats(width=32, allow_nan=True, allow_infinity=True)
    if typename in ("double", "long double"):
        return st.floats(allow_nan=True, allow_infinity=True)
    raise TypeError(f"no fuzz strategy for the IDL basic type {typename!r}")


def _message_class(t: d.NamespacedType) -> type:
    return getattr(importlib.import_module(".".join(t.namespaces)), t.name)


def for_slot(t: object, depth: int = 0) -> st.SearchStrategy:
    """Values of one field of type t (a rosidl_parser definition)."""
    if isinstance(t, d.BasicType):
        return _basic(t.typename)
    if isinstance(t, (d.UnboundedString, d.BoundedString, d.UnboundedWString, d.BoundedWString)):
        limit = getattr(t, "maximum_size", None)
        text = st.sampled_from(KNOWN_NAMES) | st.text(max_size=24)
        return text.filter(lambda s: limit is None or len(s) <= limit)
    if isinstance(t, d.NamespacedType):
        return messages(_message_class(t), depth + 1)
    if isinstance(t, d.Array):
        return st.lists(for_slot(t.value_type, depth), min_size=t.size, max_size=t.size)
    if isinstance(t, (d.BoundedSequence, d.UnboundedSequence)):
        maximum = getattr(t, "maximum_size", None)
        value = t.value_type
        if isinstance(value, d.BasicType) and value.typename in ("uint8", "octet", "char", "byte"):
            return st.binary(max_size=maximum or MAX_BYTES)
        size = min(maximum or MAX_SEQUENCE, MAX_SEQUENCE if depth < 2 else 1)
        return st.lists(for_slot(value, depth + 1), max_size=size)
    raise TypeError(f"no fuzz strategy for the IDL type {type(t).__name__}")


def _fields(cls: type) -> list[tuple[str, object]]:
    return list(zip(cls.get_fields_and_field_types(), cls.SLOT_TYPES))


@st.composite
def _message(draw: st.DrawFn, cls: type, depth: int) -> object:
    msg = cls()
    for name, slot in _fields(cls):
        setattr(msg, name, draw(for_slot(slot, depth)))
    return msg


def messages(cls: type, depth: int = 0) -> st.SearchStrategy:
    """Whole messages of cls with every field random."""
    return _message(cls, depth)


def _paths(msg: object, prefix: tuple = ()) -> list[tuple[tuple, object]]:
    """(path of attribute names / indices, slot type) of every field in the nested message."""
    out = []
    for name, slot in _fields(type(msg)):
        out.append(((*prefix, name), slot))
        value = getattr(msg, name)
        if isinstance(slot, d.NamespacedType):
            out += _paths(value, (*prefix, name))
        elif isinstance(slot, (d.UnboundedSequence, d.BoundedSequence, d.Array)) and \
                isinstance(slot.value_type, d.NamespacedType) and len(value):
            out += _paths(value[0], (*prefix, name, 0))
    return out


def _set(msg: object, path: tuple, value: object) -> None:
    target = msg
    for part in path[:-1]:
        target = target[part] if isinstance(part, int) else getattr(target, part)
    setattr(target, path[-1], value)


@st.composite
def mutations(draw: st.DrawFn, valid: object, max_fields: int = 3) -> object:
    """A copy of the valid message with 1..max_fields of its fields set to random values of their types."""
    msg = copy.deepcopy(valid)
    paths = _paths(msg)
    if not paths:  # a message without fields (an empty request)
        return msg
    for _ in range(draw(st.integers(1, max_fields))):
        path, slot = draw(st.sampled_from(paths))
        try:
            _set(msg, path, draw(for_slot(slot, len(path))))
        except (AssertionError, TypeError, ValueError, IndexError, AttributeError):
            pass  # a nested path whose parent an earlier mutation replaced
    return msg


def object_clouds(valid: object) -> st.SearchStrategy:
    """Clouds for an object-cloud input, given a valid PointCloud2 (module docstring)."""
    import numpy as np  # noqa: PLC0415 - only this strategy needs arrays

    def hostile(points: list) -> object:
        msg = copy.deepcopy(valid)
        pts = np.asarray(points, dtype="<f4").reshape(-1, 3)
        msg.width, msg.height, msg.row_step = len(pts), 1, 12 * len(pts)
        msg.data = pts.tobytes()
        return msg

    values = st.floats(allow_nan=True, allow_infinity=True, width=32)
    return st.one_of(messages(type(valid)), mutations(valid),
                     st.lists(st.tuples(values, values, values), max_size=64).map(hostile))


def grasp_requests(request_type: type) -> st.SearchStrategy:
    """RequestGrasp requests: random ones and valid ones whose max_frame_age (sec, nanosec) is at its extremes."""
    def with_age(age: tuple[int, int]) -> object:
        request = request_type(map_only=True)
        request.max_frame_age.sec, request.max_frame_age.nanosec = age
        return request

    lo, hi = _INT_RANGES["int32"]
    ages = st.tuples(st.sampled_from([lo, -1, 0, 1, 60, hi]), st.sampled_from([0, 1, 999_999_999, 2**32 - 1]))
    return st.one_of(messages(request_type), ages.map(with_age))


_HOSTILE_FLOATS = [0.0, -0.0, 1e-300, -1.5, 1e6, 1e308, -1e308, float("nan"), float("inf"), float("-inf")]
STAMP_OFFSETS_S = [0.0, -0.01, -0.05, -1.0, -30.0, 0.5, 1e6]
"""Stamps relative to now (the camera's frames): now, just before, older than the buffer's history, the future."""
ABSOLUTE_STAMPS = [(0, 0), (-2**31, 0), (2**31 - 1, 999_999_999), (1, 2**32 - 1)]
"""Stamps at the integer extremes (a nanosec beyond 1e9 too)."""


def _quaternions() -> st.SearchStrategy:
    unit = st.tuples(*[st.floats(-1, 1)] * 4).filter(lambda q: sum(v * v for v in q) > 1e-3).map(
        lambda q: tuple(v / sum(u * u for u in q) ** 0.5 for v in q))
    hostile = st.sampled_from([(0.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 2.0), (0.0, 0.0, 0.0, 1.005),
                               (float("nan"), 0.0, 0.0, 1.0), (0.0, float("inf"), 0.0, 1.0), (0.0, 0.0, 0.0, -1.0)])
    return unit | hostile


def tf_sequences(tf_message: type, frames: list[str], now_s) -> st.SearchStrategy:  # noqa: ANN001
    """Lists of 1-4 TFMessages (1-4 transforms each) between frames (plus odd names), or a loop between two frames;
    see the module docstring. frames: at least two, the first two those the nodes look up (world, the camera).
    now_s() gives the current time (seconds) when an example is drawn."""
    known = st.sampled_from(frames)
    names = st.one_of(known, known, known, st.sampled_from(["", "a" * 300, "/world", " world"]), st.text(max_size=8))
    offsets = st.sampled_from(STAMP_OFFSETS_S) | st.floats(-5.0, 5.0)
    stamps = offsets.map(lambda dt: ("relative", dt)) | st.sampled_from(ABSOLUTE_STAMPS).map(lambda s: ("absolute", s))
    values = st.sampled_from(_HOSTILE_FLOATS) | st.floats(-2.0, 2.0)

    @st.composite
    def transform(draw: st.DrawFn) -> object:
        from geometry_msgs.msg import TransformStamped  # noqa: PLC0415 - a ROS type only this strategy needs

        t = TransformStamped()
        t.header.frame_id, t.child_frame_id = draw(names), draw(names)
        kind, value = draw(stamps)
        if kind == "relative":
            ns = int((now_s() + value) * 1e9)
            t.header.stamp.sec, t.header.stamp.nanosec = ns // 1_000_000_000, ns % 1_000_000_000
        else:
            t.header.stamp.sec, t.header.stamp.nanosec = value
        tr = t.transform.translation
        tr.x, tr.y, tr.z = draw(values), draw(values), draw(values)
        r = t.transform.rotation
        r.x, r.y, r.z, r.w = draw(_quaternions())
        return t

    @st.composite
    def loop(draw: st.DrawFn) -> list:
        """Two known frames each the other's parent (in one message or two): often the first two (the frames the
        nodes look up, e.g. the camera above the world), else any two."""
        a, b = draw(st.permutations(frames[:2]) | st.permutations(frames).map(lambda p: p[:2]))
        first, second = draw(transform()), draw(transform())
        first.header.frame_id, first.child_frame_id = a, b
        second.header.frame_id, second.child_frame_id = b, a
        return ([tf_message(transforms=[first, second])] if draw(st.booleans()) else
                [tf_message(transforms=[first]), tf_message(transforms=[second])])

    messages_ = st.lists(transform(), min_size=1, max_size=4).map(lambda ts: tf_message(transforms=ts))
    return st.one_of(st.lists(messages_, min_size=1, max_size=4), loop())


def trajectory_goals(goal_type: type, valid: object, joint_names: list[str], q: list[float]) -> st.SearchStrategy:
    """FollowJointTrajectory goals: random, mutations of valid, and the arm's joints (any order) with 1-4 points whose
    positions and times are at their extremes (non-monotonic, negative, huge, NaN, beyond the joint limits)."""
    from trajectory_msgs.msg import JointTrajectoryPoint  # noqa: PLC0415

    secs = st.sampled_from([0, 0, 1, 2, -1, 10**6, 2**31 - 1])
    nsecs = st.sampled_from([0, 1, 500_000_000, 999_999_999, 2**32 - 1])
    offsets = st.sampled_from([0.0, 0.01, -0.01, 0.3, 3.0, 100.0]) | st.sampled_from(_HOSTILE_FLOATS)

    @st.composite
    def hostile(draw: st.DrawFn) -> object:
        goal = goal_type()
        order = draw(st.permutations(joint_names))
        goal.trajectory.joint_names = list(order)
        for _ in range(draw(st.integers(1, 4))):
            p = JointTrajectoryPoint(positions=[q[joint_names.index(j)] + draw(offsets) for j in order])
            if draw(st.booleans()):
                p.velocities = [draw(offsets) for _ in order]
            p.time_from_start.sec, p.time_from_start.nanosec = draw(secs), draw(nsecs)
            goal.trajectory.points.append(p)
        return goal

    return st.one_of(messages(goal_type), mutations(valid), hostile())


def gripper_goals(goal_type: type, valid: object) -> st.SearchStrategy:
    """GripperCommand goals: random, mutations of valid, and positions / efforts at their extremes."""
    def with_command(pe: tuple[float, float]) -> object:
        goal = goal_type()
        goal.command.position, goal.command.max_effort = pe
        return goal

    extremes = st.sampled_from([0.0, 0.02, 0.04, 0.0401, -0.001, 1.0] + _HOSTILE_FLOATS)
    return st.one_of(messages(goal_type), mutations(valid), st.tuples(extremes, extremes).map(with_command))


def goals(goal_type: type, valid: object) -> st.SearchStrategy:
    """Any action goal: random, or a valid one with 1-3 fields replaced."""
    return st.one_of(messages(goal_type), mutations(valid))
