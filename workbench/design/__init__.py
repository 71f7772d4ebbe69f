"""Parametric spiral columns: layer families, the design record, the generated column, checks.

Pure numpy (plus shapely for the checks' areas); no simulator, viewer or plotting library.
"""

from workbench.design.column import Column, generate_column, layer_zero
from workbench.design.presets import PRESET_DESCRIPTIONS, PRESETS, preset
from workbench.design.spec import FAMILIES, ColumnDesign, DesignError, Segment

__all__ = [
    "FAMILIES", "PRESETS", "PRESET_DESCRIPTIONS", "Column", "ColumnDesign", "DesignError", "Segment",
    "generate_column", "layer_zero", "preset",
]
