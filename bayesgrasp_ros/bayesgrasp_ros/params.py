"""Parameters as users type them: ``-p fx:=605`` is an integer to ROS, the node wants a float.

rclpy types a parameter by its default and refuses a value of another type (``InvalidParameterTypeException``, which
stopped sim_node on ``-p fx:=605``). :func:`declare` declares every parameter with dynamic typing and coerces the value
to the default's type: integers are accepted for floats (and integer lists for float lists); anything else raises
:class:`ParameterError` naming the parameter, the type it needs and the value given (the node's ``main`` prints it).
"""

from __future__ import annotations

import math

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node

__all__ = ["ParameterError", "declare", "coerce", "get", "string_list"]


class ParameterError(ValueError):
    """A parameter's value cannot be used (wrong type); the message names the parameter and what it needs."""


def coerce(name: str, value: object, default: object) -> object:
    """value converted to default's type (int -> float, [int] -> [float]); None (unset) stays None."""
    if value is None or default is None:
        return value
    if isinstance(default, bool):
        if isinstance(value, bool):
            return value
    elif isinstance(default, float):
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            return float(value)
    elif isinstance(default, int):
        if isinstance(value, int) and not isinstance(value, bool):
            return value
        if isinstance(value, float) and math.isfinite(value) and value == int(value):
            return int(value)
    elif isinstance(default, str):
        if isinstance(value, str):
            return value
    elif isinstance(default, (list, tuple)):
        items = list(value) if isinstance(value, (list, tuple)) or hasattr(value, "tolist") else None
        if items is not None and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in items):
            return [float(v) for v in items]
    else:
        return value
    raise ParameterError(f"parameter {name!r} needs a {type(default).__name__} (like {default!r}), got "
                         f"{value!r} ({type(value).__name__})")


def declare(node: Node, name: str, default: object, description: str = "",
            float_array: bool = False) -> object:
    """Declare name on node with dynamic typing and return its value coerced to default's type.

    float_array: the parameter is a float list without a default (unset: None).
    """
    desc = ParameterDescriptor(description=description, dynamic_typing=True)
    if float_array and default is None:
        value = node.declare_parameter(name, None, desc).value
        if value is None or (isinstance(value, (list, tuple)) and len(value) == 0):
            return None
        return coerce(name, value, [0.0])
    value = node.declare_parameter(name, default, desc).value
    return coerce(name, value, default)


def string_list(name: str, value: object) -> list[str]:
    """A string-array parameter's value as a list (unset, None or an empty list: []); anything else but non-empty
    strings raises :class:`ParameterError` naming the parameter."""
    if value is None:
        return []
    items = list(value) if isinstance(value, (list, tuple)) or hasattr(value, "tolist") else None
    if items is None or not all(isinstance(v, str) and v.strip() for v in items):
        raise ParameterError(f"parameter {name!r} needs a list of non-empty strings (like ['/camera2/depth']), got "
                             f"{value!r} ({type(value).__name__})")
    return [v.strip() for v in items]


def get(node: Node, name: str, default: object) -> object:
    """The current value of a declared parameter coerced like :func:`declare` (for values read at run time)."""
    value = node.get_parameter(name).value
    return coerce(name, value, default)

