"""A faster no-argument constructor, and C field getters, for rosidl message classes.

rosidl's generated ``__init__`` builds each field through ``kwargs.get(name, default)`` and the
field's property setter, and builds every nested message the same way. rclpy calls it for every
message it takes (``convert_to_py`` makes the message with no arguments, then sets each field
again), and the nodes call it for every message they build: ``Odometry()`` costs 16 us,
``LocalWorld()`` 20 us, a ``WorldObject()`` 6 us on this machine, and a 4v4 match makes some tens
of thousands of messages per simulated second.

:func:`speed_up` gives a class (and, recursively, the classes of its nested messages) an
``__init__`` whose no-argument path sets every slot directly to a fresh copy of the default the
original constructor gives: immutable values (numbers, strings) as they are, sequences and
arrays copied (``list``, ``array.array``, ``numpy.ndarray``), nested messages (alone or in a
fixed-size array) made by their own (sped-up) class; the element types of sequences of messages
are sped up too. With any argument the original constructor runs. The defaults are read once
from an instance the original constructor built, so a default a ``.msg`` file declares is kept.
A class whose defaults are of any other kind is left as it is. ``OmniNode`` calls it for every
type it publishes or subscribes.

It also makes each field's property getter ``operator.attrgetter`` of its slot (rosidl's is a
Python function returning the same slot): every field read, in the nodes and in rclpy's
``convert_from_py`` when a message is published, then runs no Python frame. A setter whose
code, with rosidl's field checks off (``ROS_PYTHON_CHECK_FIELDS`` unset, the default), only
stores the value (numbers, strings, messages, sequences of messages or strings: read from its
source) becomes the slot's own ``__set__``, so ``convert_to_py`` setting each field of a
taken message runs none either; the setters that convert (sequences of numbers into
``array.array``, fixed arrays into numpy) stay rosidl's.

Measured (warm, this machine): ``Odometry()`` 14.1 -> 2.8 us, ``LocalWorld()`` 18.9 -> 3.7 us,
``KickerState()`` 8.5 -> 1.5 us; what rclpy's take costs in Python and C
(``deserialize_message``): ``Odometry`` 54 -> 25 us, ``LocalWorld`` with 7 obstacles 166 -> 93
us, ``JointState`` 14.7 -> 9.6 us.
"""

from __future__ import annotations

import array
import ast
import inspect
import operator
import textwrap
from typing import Any

import numpy as np
from rosidl_parser import definition as d

from omni_runtime.messages import message_class

__all__ = ["speed_up"]

_IMMUTABLE = (bool, int, float, str, bytes)
_SPED_UP = "_omni_fast_init"


def _field_names(cls: Any) -> list[str] | None:
    try:
        names = list(cls.get_fields_and_field_types())
    except AttributeError:
        return None
    slots = list(getattr(cls, "__slots__", ()))
    if [f"_{n}" for n in names] + ["_check_fields"] != slots:
        return None  # not laid out as rosidl lays out its classes: leave it alone
    return names


def _plain_setter(fset: Any, name: str) -> bool:
    """Whether rosidl's setter of ``name``, its checks off, only stores the value: its body is
    ``if self._check_fields: ...`` (no else) and then ``self._<name> = value``. Setters that
    convert (sequences of numbers into ``array.array``, fixed arrays into numpy) are not."""
    try:
        tree = ast.parse(textwrap.dedent(inspect.getsource(fset)))
    except (OSError, TypeError, SyntaxError):
        return False
    func = tree.body[0] if tree.body else None
    if not isinstance(func, ast.FunctionDef) or len(func.args.args) != 2:
        return False
    self_, value = (a.arg for a in func.args.args)
    body = func.body
    if len(body) != 2 or not isinstance(body[0], ast.If) or body[0].orelse:
        return False
    test, store = body[0].test, body[1]
    return (isinstance(test, ast.Attribute) and test.attr == "_check_fields"
            and isinstance(test.value, ast.Name) and test.value.id == self_
            and isinstance(store, ast.Assign) and len(store.targets) == 1
            and isinstance(store.targets[0], ast.Attribute)
            and store.targets[0].attr == f"_{name}"
            and isinstance(store.targets[0].value, ast.Name)
            and store.targets[0].value.id == self_
            and isinstance(store.value, ast.Name) and store.value.id == value)


def speed_up(cls: Any) -> bool:
    """Give ``cls`` (a rosidl message class) the fast no-argument constructor (module
    docstring); True when it has it (now or from before)."""
    if not isinstance(cls, type):
        return False
    if cls.__dict__.get(_SPED_UP, False):
        return True
    names = _field_names(cls)
    if names is None:
        return False
    klass: Any = cls  # (a rosidl class: its __init__ is its own)
    original = klass.__init__
    template = cls()
    env: dict[str, Any] = {"_original": original, "_check": template._check_fields}
    lines = ["def __init__(self, **kwargs):",
             "    if kwargs:",
             "        return _original(self, **kwargs)",
             "    self._check_fields = _check"]
    for i, name in enumerate(names):
        value = getattr(template, f"_{name}")
        key = f"_v{i}"
        env[key] = value
        if isinstance(value, _IMMUTABLE):
            expr = key
        elif isinstance(value, list) and all(isinstance(v, _IMMUTABLE) for v in value):
            expr = f"list({key})"
        elif isinstance(value, list) and len({type(v) for v in value}) == 1 \
                and hasattr(type(value[0]), "SLOT_TYPES") and speed_up(type(value[0])):
            env[key] = type(value[0])  # a fixed-size array of messages: each one new
            expr = f"[{key}() for _ in range({len(value)})]"
        elif isinstance(value, array.array):
            env["_array"] = array.array
            expr = f"_array({key}.typecode, {key})"
        elif isinstance(value, np.ndarray):
            expr = f"{key}.copy()"
        elif hasattr(type(value), "SLOT_TYPES") and speed_up(type(value)):
            env[key] = type(value)
            expr = f"{key}()"
        else:
            return False
        lines.append(f"    self._{name} = {expr}")
    exec("\n".join(lines), env)  # the code built above from the class's own fields
    fast = env["__init__"]
    fast.__doc__ = original.__doc__
    fast.__qualname__ = f"{cls.__qualname__}.__init__"
    fast.__wrapped__ = original
    klass.__init__ = fast
    for slot_type in getattr(cls, "SLOT_TYPES", ()):  # the element types of sequences too
        element = getattr(slot_type, "value_type", None)
        if isinstance(element, d.NamespacedType):
            speed_up(message_class(element))
    for name in names:  # getters (and plain setters) in C: no Python frame for a field
        prop = cls.__dict__.get(name)
        if isinstance(prop, property) and prop.fdel is None:
            fset = prop.fset
            if not template._check_fields and _plain_setter(fset, name):
                fset = cls.__dict__[f"_{name}"].__set__
            setattr(cls, name, property(operator.attrgetter(f"_{name}"), fset, None,
                                        prop.__doc__))
    setattr(cls, _SPED_UP, True)
    return True
