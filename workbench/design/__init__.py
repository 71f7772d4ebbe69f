"""Parametric spiral columns: layer families, the design record, the generated column, checks.

Pure numpy (plus shapely for the checks' areas); no simulator, viewer or plotting library.
"""

from workbench.design.families import Family, families, family, register_family, unregister_family
from workbench.design.parameters import Parameter
from workbench.design.polygon import POLYGON, STAR
from workbench.design.polynomial import POLYNOMIAL
from workbench.design.segments import SEGMENTS, Segment

# The families the workbench ships, in the order the designer and the explore form list them.
for _shipped in (SEGMENTS, POLYGON, STAR, POLYNOMIAL):
    register_family(_shipped)

from workbench.design.column import Column, generate_column, layer_zero  # noqa: E402
from workbench.design.presets import PRESET_DESCRIPTIONS, PRESETS, preset  # noqa: E402
from workbench.design.spec import ColumnDesign, DesignError, design_parameters  # noqa: E402

__all__ = [
    "PRESETS", "PRESET_DESCRIPTIONS", "Column", "ColumnDesign", "DesignError", "Family", "Parameter", "Segment",
    "design_parameters", "families", "family", "generate_column", "layer_zero", "preset", "register_family",
    "unregister_family",
]
