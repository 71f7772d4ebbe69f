"""Plotly tables sized so that every row shows: each column as wide as its text needs (within
bounds), the figure as tall as its wrapped rows. Plotly draws a table in a fixed box and
scrolls inside it; a box too small showed 1 to 3.5 rows of the paper comparison."""

from __future__ import annotations

import math

#: Plotly's table text at its default 12 px font: about this many pixels a character, this many
#: a line, and the padding of a cell.
PX_PER_CHAR, LINE_PX, PAD_PX = 7.0, 20.0, 10.0
MIN_COLUMN_PX, MAX_COLUMN_PX = 70.0, 260.0
TITLE_PX, BOTTOM_PX = 60.0, 20.0


def column_widths_px(header, columns) -> list[float]:
    """A width per column: its longest text (header or cell) on one line, within bounds."""
    out = []
    for name, cells in zip(header, columns):
        longest = max([len(str(name)), *(len(str(c)) for c in cells)])
        out.append(min(max(longest * PX_PER_CHAR + 2 * PAD_PX, MIN_COLUMN_PX), MAX_COLUMN_PX))
    return out


def _lines(text, width_px: float) -> int:
    per_line = max(int((width_px - 2 * PAD_PX) / PX_PER_CHAR), 1)
    return max(1, math.ceil(len(str(text)) / per_line))


def row_heights_px(header, columns, widths) -> tuple[float, list[float]]:
    """(header height, each row's height), px: the most lines any cell of it wraps to."""
    head = max(_lines(h, w) for h, w in zip(header, widths)) * LINE_PX + PAD_PX
    n_rows = len(columns[0]) if columns else 0
    rows = [max(_lines(col[i], w) for col, w in zip(columns, widths)) * LINE_PX + PAD_PX for i in range(n_rows)]
    return head, rows


def table_figure(header, columns, title: str):
    """A plotly Figure of a table whose every row shows: ``columns`` a list of columns (lists
    of cell texts), ``header`` their names."""
    import plotly.graph_objects as go

    widths = column_widths_px(header, columns)
    head, rows = row_heights_px(header, columns, widths)
    fig = go.Figure(go.Table(columnwidth=widths,
                             header=dict(values=list(header), fill_color="#e8eef7", align="left"),
                             cells=dict(values=[list(c) for c in columns], align="left")))
    fig.update_layout(title=title, width=int(sum(widths) + 40), height=int(TITLE_PX + head + sum(rows) + BOTTOM_PX),
                      margin=dict(l=20, r=20, t=TITLE_PX, b=BOTTOM_PX))
    return fig
