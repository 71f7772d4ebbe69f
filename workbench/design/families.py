"""The layer families: what each declares, and the registry the design, the command line, the
designer and the explore form read.

A family module (design/segments.py, polygon.py, polynomial.py) declares a :class:`Family`: its
parameters, its layer 0, how many bricks a layer holds, and any check its parameters' ranges
cannot express. ``workbench.design`` registers the families it ships; a new one is a module and
one :func:`register_family` line (docs/design.md, "Adding a family").
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from workbench.design.errors import DesignError
from workbench.design.parameters import SHARED_PARAMETERS, Parameter


@dataclass(frozen=True)
class Family:
    """A layer family.

    name : the ``family`` of its designs.
    parameters : its own parameters, in the order the designer shows them; two families may
        share one (polygon and star share ``bricks_per_side``) by declaring the same Parameter.
    layer : ``layer(design) -> (centres (n, 2) float metres, yaw (n,) float radians)``, layer 0
        in the layer frame, in build order; generate_column centres it on its centroid.
    bricks_per_layer : ``bricks_per_layer(design) -> int`` from the parameters alone, so that a
        column past MAX_BRICKS is refused before any brick is laid; None when only the layout
        knows (the polynomial's), and then generate_column checks the total once laid.
    counted_as : how a layer's bricks are counted, in words, for that refusal
        ("sides x bricks_per_side").
    check : ``check(design)`` raises DesignError, naming the parameters, for what their ranges
        cannot say (a polynomial loop that does not close, no segments); None when nothing.
    running_layer : ``running_layer(design) -> (centres, yaw, lengths)`` like ``layer``: the odd
        courses of a running bond, every brick half a pitch further along its run, with ``lengths``
        (n,) float metres (the half bricks that close a run's ends are shorter) or None (every
        brick whole); None: the family offers only the stack bond.
    in_every_design : its parameters are held and written by every design, whatever its family.
        True for the four families design JSON has always written in full: study folders key
        their variants by the hash of that JSON. A family added since leaves it False, so its
        parameters are written in its own designs only.
    """

    name: str
    parameters: tuple[Parameter, ...]
    layer: Callable
    bricks_per_layer: Callable | None
    counted_as: str
    check: Callable | None = None
    running_layer: Callable | None = None
    in_every_design: bool = False


_REGISTRY: dict[str, Family] = {}


def register_family(new: Family) -> Family:
    """Make ``new`` a family of designs (ValueError if its name or a parameter clashes)."""
    if not isinstance(new.name, str) or not new.name or new.name in _REGISTRY:
        raise ValueError(f"family name must be a new non-empty string, got {new.name!r}")
    names = [p.name for p in new.parameters]
    if len(set(names)) != len(names):
        raise ValueError(f"family {new.name}: a parameter is declared twice in {names}")
    reserved = {"family", "name", *(p.name for p in SHARED_PARAMETERS)}
    declared = {p.name: p for f in _REGISTRY.values() for p in f.parameters}
    for p in new.parameters:
        if p.name in reserved:
            raise ValueError(f"family {new.name}: {p.name} is a parameter of every design")
        if p.name in declared and declared[p.name] != p:
            raise ValueError(f"family {new.name}: {p.name} is declared differently by another family")
        try:
            normalised = p.validated(p.default) == p.default
        except DesignError as exc:
            raise ValueError(f"family {new.name}: the default must be a valid value: {exc}") from None
        if not normalised:
            raise ValueError(f"family {new.name}: {p.name}'s default must be normalised (ints, floats, tuples)")
        if p.kind in ("int", "float") and p.slider is None:
            raise ValueError(f"family {new.name}: {p.name} needs a slider (the designer and the explore form offer it)")
    _REGISTRY[new.name] = new
    return new


def unregister_family(name: str) -> Family:
    """Forget the family ``name`` (for tests and notebooks that registered one for a while)."""
    return _REGISTRY.pop(family(name).name)


def families() -> tuple[Family, ...]:
    """Every registered family, in the order registered."""
    return tuple(_REGISTRY.values())


def family(name) -> Family:
    """The family ``name``, or DesignError listing the registered ones."""
    found = _REGISTRY.get(name) if isinstance(name, str) else None
    if found is None:
        raise DesignError(f"family must be one of {', '.join(_REGISTRY)}, got {name!r}")
    return found


def family_parameters() -> tuple[Parameter, ...]:
    """The parameters of every registered family, each once, in the order declared."""
    seen: dict[str, Parameter] = {}
    for f in _REGISTRY.values():
        for p in f.parameters:
            seen.setdefault(p.name, p)
    return tuple(seen.values())
