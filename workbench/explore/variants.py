"""Variants: the designs of a study's space, each keyed by a hash of its design JSON.

The key is the first 16 hex digits of the SHA-256 of the design's canonical JSON (sorted keys,
no spaces), so the same design has the same key in every study, on every machine: that is what
lets a study resume, and two points of a space that make the same design (varying ``sides`` of
a star, say) count once.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from typing import Any, Mapping

from workbench.design import ColumnDesign, DesignError


def canonical_json(design: Mapping[str, Any]) -> str:
    return json.dumps(design, sort_keys=True, separators=(",", ":"), allow_nan=False)


def design_key(design: Mapping[str, Any] | ColumnDesign) -> str:
    d = design.to_dict() if isinstance(design, ColumnDesign) else design
    return hashlib.sha256(canonical_json(d).encode()).hexdigest()[:16]


@dataclass(frozen=True)
class Variant:
    """One design of a study. design_json: canonical JSON (of the validated design; of the raw
    parameters when they do not make a design, and then ``error`` says why)."""

    key: str
    design_json: str
    params: tuple[tuple[str, Any], ...]
    error: str | None = None

    def design(self) -> ColumnDesign:
        return ColumnDesign.from_json(self.design_json)


def _raw_design(base: ColumnDesign, point: Mapping[str, Any]) -> dict:
    """The base's parameters with the point written in, unvalidated (for a variant whose
    values make no design: it still needs a key and a record)."""
    d = base.to_dict()
    for key, value in point.items():
        if key.startswith("segments."):
            _, i, name = key.split(".")
            if int(i) < len(d["segments"]):
                d["segments"][int(i)][name] = value
        else:
            d[key] = value
    return d


def make_variant(base: ColumnDesign, point: Mapping[str, Any]) -> tuple[Variant, ColumnDesign | None]:
    """The variant of ``base`` at ``point`` and its design (None when the values are invalid)."""
    params = tuple(point.items())
    try:
        design = base.with_overrides(dict(point)) if point else base
    except DesignError as exc:
        raw = canonical_json(_raw_design(base, point))
        return Variant(design_key(json.loads(raw)), raw, params, str(exc).splitlines()[0]), None
    text = canonical_json(design.to_dict())
    return Variant(design_key(design), text, params), design


def space_variants(base: ColumnDesign, space) -> list[Variant]:
    """Every distinct variant of ``space`` (a :class:`~workbench.explore.space.Space`) around
    ``base`` that meets its constraints, in the space's order. Invalid parameter sets are kept
    (they become failed rows); the constraints are evaluated on valid designs only."""
    seen: set[str] = set()
    out = []
    for point in space.points():
        variant, design = make_variant(base, point)
        if variant.key in seen:
            continue
        try:
            if design is not None and not space.admits(design):
                continue
        except DesignError:  # a layer that cannot be generated: the geometry stage says why
            pass
        seen.add(variant.key)
        out.append(variant)
    return out
