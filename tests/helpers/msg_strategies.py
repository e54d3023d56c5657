"""Hypothesis strategies built from ROS 2 message definitions (the generated classes' ``SLOT_TYPES``): every field
gets values of its declared type, with the extremes Hypothesis favours (integer bounds, NaN, +-inf, empty and long
sequences, empty and odd strings, names the nodes know: encodings, frame ids).

* :func:`messages` draws whole messages of a class, every field random;
* :func:`mutations` takes a valid message and replaces one to three of its fields (anywhere in the nested tree)
  with random values of their type, which reaches the checks behind the first ones a fully random message fails.
"""

from __future__ import annotations

import copy
import importlib

from hypothesis import strategies as st
from rosidl_parser import definition as d

__all__ = ["messages", "mutations", "for_slot"]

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
    raise NotImplementedError(typename)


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
    raise NotImplementedError(type(t).__name__)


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
