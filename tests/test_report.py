"""The thesis values file and the reproduction report (`hevdp reproduce --quick`)."""

from __future__ import annotations

import os
import re
from pathlib import Path

import pytest

from hevdp.studies import thesis_values as tv

ROOT = Path(__file__).resolve().parents[1]
THESIS = ROOT.parent / "shared" / "thesis" / "thesis.md"  # the shared folder beside the checkout
CHAPTER6 = ["6.1", "6.2", *[f"6.{k}" for k in range(5, 16)], *[f"C.{k}" for k in range(1, 7)]]


def test_values_file_covers_every_chapter6_table():
    assert tv.table_numbers() == CHAPTER6
    for n in CHAPTER6:
        t = tv.table(n)
        assert t["title"] and t["quantities"], n
        for r in t["rows"]:
            if r.get("withheld"):   # a withheld row carries its keys only, never a value
                assert set(r) <= {"cycle", "withheld"}, (n, r)
        for q, why in t["reasons"].items():
            assert q == "*" or q in t["quantities"], (n, q)
            assert why["reason"] and (ROOT / why["ref"]).is_file(), (n, q, why)


@pytest.mark.skipif(not THESIS.is_file(), reason="the thesis text is not on this machine")
def test_printed_values_are_the_thesis_text():
    """Every recorded number is printed in the thesis (as 6.39, 41379 or 2.57 \\cdot 10^{-4})."""
    text = THESIS.read_text()
    numbers = set()
    for m in re.finditer(r"(\d+(?:\.\d+)?)\s*\\cdot\s*10\^\{(-?\d+)\}", text):
        numbers.add(float(f"{m.group(1)}e{m.group(2)}"))
    numbers |= {float(x) for x in re.findall(r"(?<![\d.^{-])(\d+(?:\.\d+)?)(?![\d}])", text)}
    keys = {"cycle", "beta", "capacity_Ah", "hours_per_year", "life_years", "config", "dsoc", "di_A",
            "resistance_model", "cop", "item"}
    for n in CHAPTER6:
        for r in tv.rows(n):
            for k, v in r.items():
                if k in keys or tv.is_withheld(v):
                    continue
                assert float(v) in numbers, (n, k, v)


def _png_ok(p: Path) -> bool:
    """A real figure: a PNG of some size whose pixels are not all one colour."""
    import matplotlib.image as mpimg
    if p.stat().st_size < 10_000:
        return False
    img = mpimg.imread(p)
    return float(img[..., :3].std()) > 0.02


def test_report_says_why_a_table_is_missing(tmp_path):
    """A failed or absent study: its tables and figures are listed as not made, with the reason."""
    from hevdp.report.build import write_report
    from hevdp.report.entries import StudyRun, study_entries
    entries = {e["id"]: e for e in study_entries()["studies"]}
    runs = {"cost_optimal": StudyRun("cost_optimal", ROOT / "configs/cost_optimal.yaml", tmp_path / "cost_optimal", [],
                                     status="failed", reason="3 of 48 cases failed: infeasible", entry=entries["cost_optimal"]),
            "causal": StudyRun("causal", Path("configs/causal_absent.yaml"), tmp_path / "causal", [], status="skipped",
                               reason=entries["causal"]["absent"], entry=entries["causal"])}
    md, page = write_report(runs, tmp_path / "report", quick=True, wall_s=1.0)
    text = md.read_text()
    for n in CHAPTER6:
        assert f"### Table {n}:" in text, n
    block = text.split("### Table 6.9:")[1].split("### Table")[0]
    assert "Not made" in block and "3 of 48 cases failed: infeasible" in block
    assert "Fig. 6.20" in text and "not made" in text.split("**Fig. 6.20**")[1].splitlines()[0]
    assert "the causal-strategy benchmark" in text   # skipped, with the reason
    assert "id='table-6.9'" in page.read_text()


# the quick report of CI: four studies of the quick mode (the others' tables say "not part of this report")
CI_STUDIES = ["models", "reference", "cost_optimal", "thermal"]


@pytest.mark.slow
def test_quick_report(tmp_path):
    """`hevdp reproduce --quick`: every chapter-6 table appears, every figure it shows is a real image."""
    from hevdp.report.build import reproduce
    md, page = reproduce(tmp_path, quick=True, only=CI_STUDIES, jobs=1, log=lambda m: None)   # in this process (the pool: test_sweep.py)
    text, html = md.read_text(), page.read_text()
    for n in CHAPTER6:
        assert f"### Table {n}:" in text and f"id='table-{n}'" in html, n
    shown = re.findall(r"!\[[^\]]*\]\((figures/[^)]+)\)", text)
    assert len(shown) >= 12
    for f in shown:
        assert _png_ok(md.parent / f), f
    assert html.count("data:image/") == len(shown)   # self-contained: every figure embedded
    for fig in ("6.3", "6.4", "6.20", "6.27"):
        assert f"![Fig. {fig}]" in text, fig
    # the thesis's printed Braunschweig fuel of Table 6.9 (beta = 0) is compared with ours
    assert re.search(r"\| Braunschweig, beta 0 \| fuel consumption \(l\) \| 6\.39 \| \d\.\d+ \|", text)


def test_deviation_above_two_percent_quotes_the_documented_reason(tmp_path):
    import pandas as pd

    from hevdp.report import tables as rt
    from hevdp.report.build import _reason
    from hevdp.report.entries import StudyRun
    out = tmp_path / "cost_optimal"
    out.mkdir()
    pd.DataFrame([{"cycle": "braunschweig", "capacity_Ah": 40.0, "beta": 0.0, "feasible": True, "fuel_L": 6.40,
                   "aging_cyclic_nonlinear": 6.32e-5, "aging_cyclic_constant": 2.57e-4}]).to_parquet(out / "summary.parquet")
    runs = {"cost_optimal": StudyRun("cost_optimal", ROOT / "configs/cost_optimal.yaml", out, [], status="ok")}
    rep = rt.build("6.9", rt.Outputs(runs))
    got = {r.note: r for r in rep.rows if r.keys == "Braunschweig, beta 0"}
    assert got["fuel_L"].deviation == pytest.approx(6.40 / 6.39 - 1)
    assert _reason(rep, got["fuel_L"]) == ("", "")                  # within 2 %: no reason needed
    assert got["aging_nonlinear"].deviation == pytest.approx(1.0)   # twice the thesis's 3.16e-5
    why, ref = _reason(rep, got["aging_nonlinear"])
    assert ref == "docs/aging.md" and "Woehler" in why
    assert got["aging_constant"].deviation == pytest.approx(0.0)


def test_unknown_study_is_a_clear_error(tmp_path):
    from hevdp.errors import InputError
    from hevdp.report.build import reproduce
    with pytest.raises(InputError, match="--only bogus: not a study of the report"):
        reproduce(tmp_path, only=["bogus"], log=lambda m: None)


def test_report_names_the_machine_and_each_studys_time(tmp_path):
    """The report's head names the CPU (its model from cpuinfo) and the wall time; the studies'
    table gives each study's own time."""
    from hevdp.report.build import machine, write_report
    from hevdp.report.entries import StudyRun, study_entries
    info = tmp_path / "cpuinfo"
    info.write_text("processor\t: 0\nvendor_id\t: AuthenticAMD\nmodel name\t: AMD EPYC  7B13 64-Core Processor\n")
    assert machine(info).startswith(f"{os.cpu_count()} cores (AMD EPYC 7B13 64-Core Processor")
    assert "cores (" in machine(tmp_path / "absent") and "AVX-512" in machine(tmp_path / "absent")
    entries = {e["id"]: e for e in study_entries()["studies"]}
    runs = {"periodic": StudyRun("periodic", ROOT / "configs/periodic.yaml", tmp_path / "periodic", [], status="ok",
                                 seconds=1234.4, entry=entries["periodic"])}
    md, _ = write_report(runs, tmp_path / "report", quick=True, wall_s=1500.2)
    text = md.read_text()
    assert f"Wall time 1500 s on {machine()}" in text
    assert re.search(r"\| periodic \| [^|]+ \| `[^`]*` \| ok \| 1234 \|", text)
