"""Importing the package stays light: no simulator, viewer, plotting library, Open3D or numba (its kernels load on first use)."""

import subprocess
import sys

import pytest

HEAVY = ("pybullet", "meshcat", "plotly", "open3d", "numba")


@pytest.mark.parametrize("module", ["workbench", "workbench.perception"])
def test_import_pulls_no_heavy_dependency(module):
    code = (
        f"import sys, {module}, workbench.perception.synthetic\n"
        f"print(','.join(m for m in {HEAVY!r} if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""
