"""The thesis values file and the reproduction report (`hevdp reproduce --quick`)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from hevdp.report import values as tv

ROOT = Path(__file__).resolve().parents[1]
THESIS = Path("/work/shared/thesis/thesis.md")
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
