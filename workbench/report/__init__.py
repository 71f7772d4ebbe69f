"""The design report (``workbench report``): a PDF and an HTML page an architect hands on, with the
drawings as DXF and SVG for CAD (docs/report.md).

- ``quantities``: the bill of quantities at unit costs the user sets;
- ``drawings``: plans of the courses and an elevation, to scale, as DXF and SVG;
- ``document``: the analysis gathered once and written as ``report.pdf`` and ``report.html``.
"""

from workbench.report.document import REPORT_FILES, ReportData, report_data, write_report
from workbench.report.quantities import BillOfQuantities, UnitCosts, bill_of_quantities

__all__ = ["REPORT_FILES", "BillOfQuantities", "ReportData", "UnitCosts", "bill_of_quantities", "report_data",
           "write_report"]
