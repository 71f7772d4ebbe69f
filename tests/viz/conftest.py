import pytest


class FakeVis:
    """Records meshcat calls: (kind, path, payload)."""

    def __init__(self, log=None, path=""):
        self.log = [] if log is None else log
        self.path = path

    def __getitem__(self, path):
        return FakeVis(self.log, f"{self.path}/{path}".lstrip("/") if self.path else path)

    def set_object(self, geometry, material=None):
        self.log.append(("set_object", self.path, geometry))

    def set_property(self, key, value):
        self.log.append(("set_property", self.path, (key, value)))

    def set_transform(self, matrix):
        self.log.append(("set_transform", self.path, matrix))

    def delete(self):
        self.log.append(("delete", self.path, None))

    def objects(self, path):
        return [g for kind, p, g in self.log if kind == "set_object" and p == path]


@pytest.fixture
def fake_vis():
    return FakeVis()
