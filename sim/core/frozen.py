"""Frozen dataclasses built per frame without their ``__init__``'s cost.

A frozen dataclass's ``__init__`` sets each field through ``object.__setattr__`` (the class's
own ``__setattr__`` refuses): about 0.15 us per field, 1.6 us for an 11-field box, and a camera
frame builds a dozen such records (boxes, camera views, truth, detections, their tracked copies).
:func:`with_make` gives such a class ``make(**fields)``: the instance's ``__dict__`` is the
keyword dict itself, so it is the same object as ``cls(**fields)`` (fields, ``==``, ``hash``,
``repr``, pickling), still frozen, at about 0.7 us. ``make`` takes the fields by keyword
(fields left out take their default; an unknown name or a missing field without a plain
default raises ``TypeError``); ``vars()`` is in field order, as ``__init__`` gives it, when
some fields are left out or all are given in that order. For classes without
``__post_init__`` (nothing is computed or checked at construction).
"""

from __future__ import annotations

import dataclasses

__all__ = ["with_make"]


def with_make(cls):
    """Class decorator (above ``@dataclass(frozen=True)``): adds ``cls.make(**fields)``,
    ``cls.from_dict(fields)`` (the same from a dict) and ``cls.replaced(obj, **changes)``
    (``dataclasses.replace`` for such a class)."""
    if not (dataclasses.is_dataclass(cls) and cls.__dataclass_params__.frozen):
        raise TypeError(f"{cls.__name__}: with_make needs a frozen dataclass")
    if hasattr(cls, "__post_init__") or any(not f.init for f in dataclasses.fields(cls)):
        raise TypeError(f"{cls.__name__}: with_make needs every field set by __init__ and no __post_init__")
    names = frozenset(f.name for f in dataclasses.fields(cls))
    # Every field in field order with its plain default (None for the ones that must be
    # given, which make checks are; a default_factory field must be given too).
    template = {f.name: (None if f.default is dataclasses.MISSING else f.default) for f in dataclasses.fields(cls)}
    required = frozenset(f.name for f in dataclasses.fields(cls) if f.default is dataclasses.MISSING)
    n_names = len(names)
    new, set_attr = object.__new__, object.__setattr__

    def build(values: dict, owned: bool):
        if len(values) != n_names or values.keys() != names:  # the length first: the usual partial call skips the set comparison
            if not names.issuperset(values):
                raise TypeError(f"{cls.__name__}.make: unknown fields {sorted(values.keys() - names)}")
            if not required.issubset(values):
                raise TypeError(f"{cls.__name__}.make: missing fields {sorted(required - values.keys())}")
            # The defaults updated with the values: the attributes in field order, as __init__ sets them.
            full = dict(template)
            full.update(values)
            values = full
        elif not owned:
            values = dict(values)  # the caller's dict is not the instance's
        obj = new(cls)
        set_attr(obj, "__dict__", values)
        return obj

    def make(**values):
        return build(values, True)

    def from_dict(values: dict):
        return build(values, False)

    def replaced(obj, **changes):
        if not names.issuperset(changes):
            raise TypeError(f"{cls.__name__}.replaced: unknown fields {sorted(changes.keys() - names)}")
        values = dict(obj.__dict__)
        values.update(changes)
        out = new(cls)
        set_attr(out, "__dict__", values)
        return out

    make.__doc__ = f"``{cls.__name__}(**fields)`` without the frozen __init__ (sim/core/frozen.py): the fields by keyword."
    from_dict.__doc__ = f"``{cls.__name__}.make(**values)`` from a dict, without building the keywords (a wide record's saving)."
    replaced.__doc__ = f"``dataclasses.replace(obj, **changes)`` for a {cls.__name__} (sim/core/frozen.py)."
    cls.make = staticmethod(make)
    cls.from_dict = staticmethod(from_dict)
    cls.replaced = staticmethod(replaced)
    return cls
