"""A slider with a box to type its value in, that never clamps silently.

ipywidgets' slider clamps a typed readout to its range in the browser, so the kernel never learns
what was typed (gap 0.3 m arrived as 0.05 m, and the design went on with it). Here the readout is
a number box of its own: a value inside the slider's range moves the slider; one beyond it but
inside the parameter's range widens the slider and says so under the field; one outside the
parameter's range is refused there, naming the range, and the box goes back to the slider's value.
"""

from __future__ import annotations

import html


def _fmt(value: float) -> str:
    return f"{value:g}"


class TypedSlider:
    """``widget``: the slider, its number box and a note under them. ``slider`` is the panel's
    control (its value is what the design reads); ``lo``, ``hi``: the parameter's range in the
    slider's unit (``unit``), ``label`` its words."""

    def __init__(self, w, slider, lo: float, hi: float, unit: str, label: str, integer: bool = False):
        self.slider, self.lo, self.hi, self.unit, self.label = slider, lo, hi, unit, label
        slider.readout = False
        self.box = (w.IntText if integer else w.FloatText)(value=slider.value, layout=w.Layout(width="90px"),
                                                           tooltip=f"type a value: {_fmt(lo)} to {_fmt(hi)} {unit}")
        self.note = w.HTML(layout=w.Layout(display="none"))
        self.widget = w.VBox([w.HBox([slider, self.box]), self.note])
        self._syncing = False
        slider.observe(self._from_slider, names="value")
        self.box.observe(self._from_box, names="value")

    def _say(self, text: str, colour: str) -> None:
        self.note.value = f"<div class='wb-field-note' style='color:{colour};font-size:90%'>{html.escape(text, quote=False)}</div>"
        self.note.layout.display = None

    def _from_slider(self, change) -> None:
        # The browser's slider steps in floating point (100.00000000000001 mm): show it rounded.
        shown = change["new"] if isinstance(change["new"], int) else round(change["new"], 6)
        if self.box.value != shown:
            self._syncing = True
            try:
                self.box.value = shown
            finally:
                self._syncing = False

    def _from_box(self, change) -> None:
        if self._syncing:
            return
        value, s = change["new"], self.slider
        unit = f" {self.unit}" if self.unit else ""
        self.note.layout.display = "none"
        if not self.lo <= value <= self.hi:
            self._say(f"{self.label} must be from {_fmt(self.lo)} to {_fmt(self.hi)}{unit}; {_fmt(value)}{unit} "
                      f"was not applied (it stays {_fmt(s.value)}{unit})", "#c62828")
            self._syncing = True
            try:
                self.box.value = s.value
            finally:
                self._syncing = False
            return
        if not s.min <= value <= s.max:
            s.min, s.max = min(s.min, value), max(s.max, value)
            self._say(f"{_fmt(value)}{unit} is beyond the slider's usual range: the slider now reaches it", "#a15c00")
        s.value = value
