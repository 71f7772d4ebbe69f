"""Tables sized so that every row shows (the paper comparison showed 1 to 3.5 rows before)."""

from workbench.viz.tables import LINE_PX, PAD_PX, TITLE_PX, column_widths_px, row_heights_px, table_figure


def test_every_row_and_every_wrapped_line_has_room():
    header = ["metric", "a very long column header that wraps onto several lines of the header"]
    columns = [["one", "two", "three"], ["short", "x" * 600, "y"]]  # one cell of 600 characters
    fig = table_figure(header, columns, "t")
    widths = column_widths_px(header, columns)
    head, rows = row_heights_px(header, columns, widths)
    assert rows[0] == rows[2] == LINE_PX + PAD_PX and rows[1] > 10 * LINE_PX  # the long cell wraps, its row grows
    assert fig.layout.height >= TITLE_PX + head + sum(rows)
    assert list(fig.data[0].columnwidth) == widths and fig.layout.width >= sum(widths)
    assert list(fig.data[0].cells.values[1]) == columns[1]


def test_the_paper_table_of_six_runs_shows_all_its_rows():
    from workbench.viz import dashboard

    runs = _six_runs()
    fig = dashboard.paper_table(runs)
    rows = dashboard.comparison_rows(runs)
    header = list(fig.data[0].header.values)
    widths = column_widths_px(header, [list(c) for c in zip(*rows)])
    _, heights = row_heights_px(header, [list(c) for c in zip(*rows)], widths)
    assert len(heights) == len(rows) and fig.layout.height >= TITLE_PX + sum(heights)


def _six_runs():
    import numpy as np

    from workbench.io.run_folder import RunData
    from workbench.viz.dashboard import PAPER_VALUES

    rng = np.random.default_rng(0)
    names = ("parallel", "orthogonal", "triangle", "square", "concave-decagon", "polynomial")
    return [RunData(name, {k: rng.random(12) for k in PAPER_VALUES}) for name in names]
