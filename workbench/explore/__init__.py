"""Design-space exploration: thousands of column variants evaluated on Dask, stored, ranked.

A :class:`Study` is a base design, a parameter space (``space.py``) and the stages each variant
goes through (``stages.py``: geometry, buildable, simulate). ``run_study`` evaluates the
variants on a Dask cluster (``engine.py``: a LocalCluster, or an existing one) and streams one
row per variant into a Parquet dataset (``store.py``); ``load_study`` reads it back;
``rank.py`` finds the Pareto front. Dask and pyarrow load only when a study runs or is read.
"""

from workbench.explore.rank import Objective, best_variants, pareto_front, parse_objective
from workbench.explore.space import Axis, Constraint, Space, SpaceError, parse_axis, parse_constraint
from workbench.explore.stages import STAGES, StageSettings, evaluate
from workbench.explore.study import Study, StudyResults, load_study, read_study_file
from workbench.explore.variants import Variant, design_key


def run_study(study, out_dir, **kwargs):
    """Evaluate ``study`` into ``out_dir`` (see :func:`workbench.explore.engine.run_study`)."""
    from workbench.explore.engine import run_study as _run

    return _run(study, out_dir, **kwargs)


__all__ = [
    "STAGES", "Axis", "Constraint", "Objective", "Space", "SpaceError", "StageSettings", "Study", "StudyResults",
    "Variant", "best_variants", "design_key", "evaluate", "load_study", "pareto_front", "parse_axis",
    "parse_constraint", "parse_objective", "read_study_file", "run_study",
]
