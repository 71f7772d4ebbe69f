"""Spiral brick column workbench.

Design spiral brick columns (``workbench.design``), export them (``workbench.io``), estimate brick
poses from depth images (``workbench.perception``), and simulate their robotic assembly
(``workbench.sim``). Importing this package loads only numpy-level dependencies; simulators,
viewers and plotting libraries are imported by the submodules that need them.
"""

__version__ = "0.1.0"
