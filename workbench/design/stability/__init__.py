"""Static stability of a column as built: the centre-of-mass screen and the rigid-block
equilibrium analysis with friction, for the complete column and every build state.

One door: :class:`StabilityAnalysis` (``analysis.py``), whose stages are the screen, the complete
column's verdict, the build states and the load factor, each cancellable; ``report()`` gathers
them into an :class:`EquilibriumReport`. Behind it, one module per job:

- ``contacts``: the contact polygons (clipped pieces, and the flattened form of the programmes);
- ``screen``: the centre-of-mass screen;
- ``model``: the joint model (friction, mortar, density) and the shared tolerances;
- ``programmes``: the equilibrium programmes, assembled once, and the proof of one state;
- ``build_states``: the sweep over the build states; ``load_paths``: its proofs without a
  programme;
- ``load_factor``: the horizontal load factor, and the verdict's default margin;
- ``least_mortar``: the least joint strength that makes every build state stand;
- ``lp``, ``banded_interior_point``, ``normal_equations``: the solvers (HiGHS, the banded interior
  point method and its banded normal equations, Clarabel);
- ``report``: the record of what the analysis found.
"""

from workbench.design.stability.analysis import StabilityAnalysis
from workbench.design.stability.load_factor import LOAD_DIRECTIONS, MAX_LOAD_FACTOR, MIN_LOAD_FACTOR
from workbench.design.stability.model import AnalysisCancelled, JointModel
from workbench.design.stability.report import EquilibriumReport, Joint

__all__ = ["LOAD_DIRECTIONS", "MAX_LOAD_FACTOR", "MIN_LOAD_FACTOR", "AnalysisCancelled", "EquilibriumReport", "Joint", "JointModel", "StabilityAnalysis"]
