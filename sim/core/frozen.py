"""Frozen dataclasses built per frame without their ``__init__``'s cost.

A frozen dataclass's ``__init__`` sets each field through ``object.__setattr__`` (the class's
own ``__setattr__`` refuses): about 0.15 us per field, 1.6 us for an 11-field box, and a camera
frame builds a dozen such records (boxes, camera views, truth, detections, their tracked copies).
:func:`with_make` gives such a class ``make(**fields)``: the instance's ``__dict__`` is the
keyword dict itself, so it is the same object as ``cls(**fields)`` (fields, ``==``, ``hash``,
``repr``, pickling), still frozen, at about 0.7 us. ``make`` takes the fields by keyword
(fields left out take their default; an unknown name or a missing field without a plain
default raises ``TypeError``); given all of them in field order, ``vars()`` is in the order
``__init__`` gives too. For classes without ``__post_init__`` (nothing is computed or checked at
construction).
"""

from __future__ import annotations

import dataclasses

__all__ = ["with_make"]


def with_make(cls):
    """Class decorator (above ``@dataclass(frozen=True)``): adds ``cls.make(**fields)`` and
    ``cls.replaced(obj, **changes)`` (``dataclasses.replace`` for such a class)."""
    if not (dataclasses.is_dataclass(cls) and cls.__dataclass_params__.frozen):
        raise TypeError(f"{cls.__name__}: with_make needs a frozen dataclass")
    if hasattr(cls, "__post_init__") or any(not f.init for f in dataclasses.fields(cls)):
        raise TypeError(f"{cls.__name__}: with_make needs every field set by __init__ and no __post_init__")
    names = frozenset(f.name for f in dataclasses.fields(cls))
    # Plain defaults, in field order (a default_factory field must be given).
    defaults = {f.name: f.default for f in dataclasses.fields(cls) if f.default is not dataclasses.MISSING}
    required = names - defaults.keys()
    new, set_attr = object.__new__, object.__setattr__

    def make(**values):
        if values.keys() != names:
            if not names.issuperset(values) or not required.issubset(values):
                raise TypeError(f"{cls.__name__}.make: unknown fields {sorted(values.keys() - names)}, missing {sorted(required - values.keys())}")
            values = {**defaults, **values}
        obj = new(cls)
        set_attr(obj, "__dict__", values)
        return obj

    def replaced(obj, **changes):
        if not names.issuperset(changes):
            raise TypeError(f"{cls.__name__}.replaced: unknown fields {sorted(changes.keys() - names)}")
        values = dict(obj.__dict__)
        values.update(changes)
        out = new(cls)
        set_attr(out, "__dict__", values)
        return out

    make.__doc__ = f"``{cls.__name__}(**fields)`` without the frozen __init__ (sim/core/frozen.py): the fields by keyword."
    replaced.__doc__ = f"``dataclasses.replace(obj, **changes)`` for a {cls.__name__} (sim/core/frozen.py)."
    cls.make = staticmethod(make)
    cls.replaced = staticmethod(replaced)
    return cls
