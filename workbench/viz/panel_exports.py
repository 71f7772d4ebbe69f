"""The designer's exports: the files a button or a call writes, named after the design, and
what a button says first (a design that fails its checks, a file it would replace)."""

from __future__ import annotations

import html
import os
import re
from pathlib import Path

from workbench.viz.panel_summary import error_html


class PanelExports:
    """Mixed into :class:`~workbench.viz.panel.DesignerPanel`: reads its ``design``, ``column``,
    ``report``, ``analysing`` and ``out_dir``, writes its ``exported`` and ``export_anyway``."""

    def _stem(self) -> str:
        """The design's name as a file name: letters, digits, '.', '-' and '_' kept, the rest '_'."""
        return re.sub(r"[^A-Za-z0-9._-]+", "_", self.design.name).strip("._") or "custom"

    def export_csv(self, path=None, confirmed: bool = True) -> Path | None:
        from workbench.io import write_poses_csv

        return self._export(lambda p: write_poses_csv(p, self.column),
                            path or self.out_dir / f"{self._stem()}_poses.csv", confirmed)

    def export_mesh(self, path=None, fmt: str = "glb", confirmed: bool = True) -> Path | None:
        """The column as ``out/<name>.<fmt>`` (a suffix of ``workbench.io.exports.EXPORT_FORMATS``,
        the file ending in its ``file_suffix``; docs/export.md), or ``path``."""
        from workbench.io.exports import EXPORT_FORMATS, export_mesh

        name = f"{self._stem()}{EXPORT_FORMATS[fmt].file_suffix}" if fmt in EXPORT_FORMATS else f"{self._stem()}.{fmt}"
        return self._export(lambda p: export_mesh(self.column, p), path or self.out_dir / name, confirmed)

    def export_design(self, path=None, confirmed: bool = True) -> Path | None:
        """The design JSON; ``out/design.json`` is what the simulate notebook picks up."""
        from workbench.io import write_design_json

        return self._export(lambda p: write_design_json(p, self.design), path or self.out_dir / "design.json",
                            confirmed)

    def export_report(self, path=None, confirmed: bool = True, wait: bool = False):
        """The design report into ``out/<name>_report/`` (or the folder ``path``;
        :func:`workbench.report.write_report`), in a thread: the panel says when it is written.
        A folder holding a report already is named first (a button); ``wait``: block until
        written and return the thread."""
        import threading

        from workbench.report import REPORT_FILES, write_report

        folder = Path(path) if path is not None else self.out_dir / f"{self._stem()}_report"
        if not confirmed and any((folder / name).exists() for name in REPORT_FILES):
            self._pending_export = ("report", folder)
            self.exported.value = ("<div class='wb-export-warning' style='color:#a15c00'><b>Not written yet:</b> "
                                   f"{html.escape(str(folder))} holds a report that would be replaced.</div>")
            self.export_anyway.layout.display = None
            return None
        self._pending_export = None
        self.export_anyway.layout.display = "none"
        design = self.design
        self.exported.value = "<div class='wb-exported'><i>writing the report (analysis, drawings, PDF)…</i></div>"

        def work():
            try:
                paths = write_report(design, folder)
            except (ValueError, OSError, RuntimeError) as exc:
                self.exported.value = error_html(f"the report failed: {exc}")
                return
            self.exported.value = (f"<div class='wb-exported'>wrote the report: "
                                   f"<code>{html.escape(os.path.abspath(paths['report.pdf']))}</code> and "
                                   f"{len(paths) - 1} more files beside it</div>")

        thread = threading.Thread(target=work, name="designer-report", daemon=True)
        thread.start()
        if wait:
            thread.join()
        return thread

    def _export(self, write, path, confirmed: bool = True) -> Path | None:
        """Write ``path``. Unconfirmed (a button), a design that fails its checks or a file that
        exists is first named, with an "export anyway" button; code that calls an export has
        asked for it and is not stopped."""
        path = Path(path)
        if not confirmed:
            doubts = []
            # What is known to fail: while the analysis runs, "not verified" is not a failure yet.
            failures = [f for f in (self.report.failures if self.report is not None else ())
                        if not (self.analysing and f.startswith("stability: not verified"))]
            if failures:
                doubts.append(f"the design fails its checks ({failures[0]})")
            if path.exists():
                doubts.append(f"{path} exists and would be replaced")
            if doubts:
                self._pending_export = (write, path)
                self.exported.value = ("<div class='wb-export-warning' style='color:#a15c00'><b>Not written yet:</b> "
                                       + "; ".join(html.escape(d) for d in doubts) + ".</div>")
                self.export_anyway.layout.display = None
                return None
        self._pending_export = None
        self.export_anyway.layout.display = "none"
        try:
            out = write(path)
        except (ValueError, OSError) as exc:
            self.exported.value = error_html(f"export failed: {exc}")
            return None
        self.exported.value = f"<div class='wb-exported'>wrote <code>{html.escape(os.path.abspath(out))}</code></div>"
        return out

    def _export_pending(self) -> Path | None:
        if self._pending_export is None:
            return None
        write, path = self._pending_export
        if write == "report":  # it writes in the background and says so itself
            return self.export_report(path)
        return self._export(write, path)
