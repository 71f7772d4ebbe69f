"""The design report: the bill of quantities (known answers), the drawings read back by ezdxf and
as SVG, the PDF read back (its text, its rendered pages) and the HTML, and the command."""

import xml.etree.ElementTree as ET
from html.parser import HTMLParser

import numpy as np
import pytest

from workbench.design import DesignError, generate_column, preset
from workbench.report import REPORT_FILES, UnitCosts, bill_of_quantities, write_report
from workbench.report.drawings import INSUNITS_MM, report_views, view_svg, write_plan_dxf

ezdxf = pytest.importorskip("ezdxf")


class _Mortar:  # the two fields of a LeastMortar the bill reads
    mpa, area_m2 = 0.04, 0.25


def test_the_bill_counts_bricks_by_size_and_prices_them():
    column = generate_column(preset("parallel", layers=3, bond="running"))  # 8 + 10 + 8 bricks, 4 of them halves
    bill = bill_of_quantities(column, _Mortar(), UnitCosts(brick=0.5, half_brick=0.25, mortar_m2=10.0))
    (whole, half, mortar) = bill.lines
    assert (whole.item, whole.quantity, whole.cost) == ("brick 100 x 50 x 25 mm", 22, 11.0)
    assert (half.item, half.quantity, half.cost) == ("half brick 47.5 x 50 x 25 mm", 4, 1.0)
    assert mortar.quantity == 0.25 and mortar.cost == pytest.approx(2.5) and "0.04 MPa" in mortar.item
    assert bill.total == pytest.approx(14.5) and not bill.default_costs
    assert bill.mass_kg == pytest.approx((22 * 0.1 + 4 * 0.0475) * 0.05 * 0.025 * 1800)
    assert bill_of_quantities(column).default_costs and len(bill_of_quantities(column).lines) == 2  # dry: no mortar
    with pytest.raises(DesignError, match=r"half_brick cost must be a number in \[0, 1e6\] EUR, got -1"):
        UnitCosts(half_brick=-1)


def test_the_plan_dxf_has_a_layer_per_course_and_a_closed_polyline_per_brick_in_mm(tmp_path):
    column = generate_column(preset("square", layers=3))
    doc = ezdxf.readfile(write_plan_dxf(column, tmp_path / "plan.dxf"))
    assert doc.header["$INSUNITS"] == INSUNITS_MM == 4
    assert {"Course 1", "Course 2", "Course 3", "Dimensions"} <= {layer.dxf.name for layer in doc.layers}
    lines = list(doc.modelspace().query("LWPOLYLINE"))
    assert len(lines) == len(column) and all(line.closed for line in lines)
    for line, k, corners in zip(lines, column.layer, column.footprints_xy()):
        assert line.dxf.layer == f"Course {k + 1}"
        assert np.allclose(np.array(line.get_points("xy")), 1000 * corners, atol=1e-9)
    assert len(doc.modelspace().query("DIMENSION")) == 2


def test_the_svg_drawings_are_in_millimetres_with_their_dimensions():
    column = generate_column(preset("triangle", layers=4))
    views = report_views(column)
    assert [v.title.split(",")[0] for v in views] == ["plan"] * 4 + ["elevation"]
    for view in views:
        root = ET.fromstring(view_svg(view, column.n_layers))
        ns = {"s": "http://www.w3.org/2000/svg"}
        assert root.get("width").endswith("mm") and len(root.findall("s:polygon", ns)) == len(view.outlines_mm)
        lo, hi = view.extent_mm
        texts = [t.text for t in root.findall("s:text", ns)]
        assert f"{hi[0] - lo[0]:.0f}" in texts and f"{hi[1] - lo[1]:.0f}" in texts
    elevation = views[4]
    assert elevation.extent_mm[1][1] == pytest.approx(1000 * 4 * 0.025)  # four courses of 25 mm


class _Tags(HTMLParser):
    def __init__(self):
        super().__init__()
        self.tags = []

    def handle_starttag(self, tag, attrs):
        self.tags.append(tag)


def test_the_report_reads_back_as_text_and_rendered_pages(tmp_path):
    pypdf = pytest.importorskip("pypdf")
    pdfium = pytest.importorskip("pypdfium2")

    paths = write_report(preset("parallel", layers=6), tmp_path, UnitCosts(brick=0.5))
    assert sorted(p.name for p in paths.values()) == sorted(REPORT_FILES) and all(p.exists() for p in paths.values())
    text = " ".join(page.extract_text() for page in pypdf.PdfReader(paths["report.pdf"]).pages)
    for words in ("parallel: design report", "It does not stand dry", "mortar of", "With a running bond",
                  "Bill of quantities", "brick 100 x 50 x 25 mm", "48 pcs", "24.00 EUR", "Planned build time",
                  "Pre-flight"):
        assert words in " ".join(text.split()), words
    pdf = pdfium.PdfDocument(str(paths["report.pdf"]))
    try:
        assert len(pdf) == 6  # facts and verdict, the view, the plans, the elevation, the tension map, the bill
        assert all(np.allclose(pdf[i].get_size(), (595, 842), atol=1) for i in range(len(pdf)))  # A4
        drawn = [np.asarray(pdf[i].render(scale=0.5).to_pil().convert("L")) for i in (1, 2, 4)]
        assert all((page < 200).mean() > 0.01 for page in drawn)  # the render, the plans and the map are drawn
    finally:
        pdf.close()
    parser = _Tags()
    page = paths["report.html"].read_text()
    parser.feed(page)
    assert parser.tags.count("svg") == 5 and parser.tags.count("img") == 2 and parser.tags.count("table") == 2
    assert "It does not stand dry" in page and "24.00 EUR" in page


def test_the_command_writes_the_report(tmp_path, capsys):
    from workbench.cli import main

    rc = main(["report", "square", "--set", "layers=2", "--out", str(tmp_path), "--no-robot", "--currency", "CHF"])
    assert rc == 0 and all((tmp_path / name).exists() for name in REPORT_FILES)
    assert "CHF" in (tmp_path / "report.html").read_text() and "report.pdf" in capsys.readouterr().out
    assert main(["report", "square", "--out", str(tmp_path), "--cost-mortar-m2", "nan"]) == 2
    assert "mortar_m2 cost must be a number" in capsys.readouterr().err
