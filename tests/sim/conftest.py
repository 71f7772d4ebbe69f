import pytest

pytest.importorskip("pybullet")


@pytest.fixture(scope="session")
def one_layer_square():
    from workbench.design import generate_column, preset

    return generate_column(preset("square", layers=1))
