"""The cycle library (cycles/index.yaml): checksums, published characteristics, cycles built
from their tables, import of the sources' own formats, the listing and name resolution, and
the import guards (regular files only, no shadowed names)."""

from __future__ import annotations

import hashlib
import os
from decimal import Decimal
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from hevdp import cycle_definitions, cycle_index
from hevdp import cycles as cyc
from hevdp.cycles import (CycleError, Cycle, _csv_text, find_cycle, idle_span_s, import_cycle, kinematics,
                          load_cycle, read_cycle_file)

from cli_harness import hevdp as cli

ROOT = Path(__file__).resolve().parents[1]
CYCLES = ROOT / "cycles"
ENTRIES = {e.name: e for e in cycle_index.entries()}
SHIPPED = [e for e in ENTRIES.values() if e.shipped]
KEYS = ("duration_s", "length_km", "mean_speed_kmh", "max_speed_kmh", "idle_time_s")
PUBLISHED = [(e.name, k) for e in SHIPPED for k in KEYS if k in e.published]


def last_digit(value) -> float:
    """One unit of the last digit a published figure is written with (10.9 -> 0.1, 1369 -> 1)."""
    exponent = Decimal(repr(value)).normalize().as_tuple().exponent
    return float(Decimal(1).scaleb(min(exponent, 0)))


def measured(entry, key: str) -> float:
    step = round(float(np.min(np.diff(read_cycle_file(CYCLES / entry.file).time_s))), 6)
    uniform = load_cycle(str(CYCLES / entry.file), dt_s=step)
    if key == "idle_time_s" and entry.idle_rule == "spans":
        return idle_span_s(uniform)
    return kinematics(uniform)[key]


def test_library_size():
    """At least 20 cycles, 6 of them bus cycles, shipped or importable with a recipe."""
    assert len(ENTRIES) >= 20 and sum(e.kind == "bus" for e in ENTRIES.values()) >= 6
    assert len(SHIPPED) >= 20
    for e in ENTRIES.values():
        assert e.kind in cycle_index.KINDS and e.status in cycle_index.STATUSES and e.licence, e.name
        assert e.shipped or "hevdp cycles import" in e.recipe, e.name


@pytest.mark.parametrize("entry", SHIPPED, ids=lambda e: e.name)
def test_shipped_file_matches_its_checksum(entry):
    assert hashlib.sha256((CYCLES / entry.file).read_bytes()).hexdigest() == entry.sha256


def test_every_shipped_csv_is_in_the_index():
    assert {p.name for p in CYCLES.glob("*.csv")} == {e.file for e in SHIPPED}


def test_licence_notices_ship_beside_the_files():
    """The ADVISOR and Apache licences require their notice with every copy."""
    for e in SHIPPED:
        for notice in ("ADVISOR-license.txt", "FASTSim-LICENSE.txt"):
            if notice in e.licence:
                assert (CYCLES / "LICENSES" / notice).is_file()


@pytest.mark.parametrize("name,key", PUBLISHED)
def test_published_characteristics(name, key):
    """Duration exactly; the rest within 1 % or one unit of the publication's last digit, unless
    the index states a wider tolerance with its reason (notes)."""
    entry = ENTRIES[name]
    published = entry.published[key]
    value = measured(entry, key)
    if key == "duration_s":
        assert value == published
        return
    tol = entry.tolerance.get(key, max(0.01 * abs(published), last_digit(published)))
    assert abs(value - published) <= tol, (name, key, value, published, tol)
    if key in entry.tolerance:
        assert entry.notes, f"{name}: a wider tolerance needs its reason in notes"


@pytest.mark.parametrize("name", sorted(cycle_definitions.BUILDERS))
def test_built_cycle_is_the_shipped_file(name):
    """The shipped CSV is exactly what the definition builds."""
    assert ENTRIES[name].built_from
    assert _csv_text(cycle_definitions.build(name)) == (CYCLES / f"{name}.csv").read_text()


def test_built_tables_give_the_published_figures():
    """The regulation's tables themselves: ECE-15 195 s, 1.013 km, 50 km/h, idle 60 s; EUDC 400 s,
    6.955 km, 120 km/h; NEDC 1180 s; a 10-mode block of the 10-15 mode 135 s, 0.664 km, 40 km/h."""
    ece = kinematics(cycle_definitions.ece15())
    assert ece["duration_s"] == 195 and ece["max_speed_kmh"] == 50
    assert abs(ece["length_km"] - 1.013) < 0.005 and idle_span_s(cycle_definitions.ece15()) == 60
    eudc = kinematics(cycle_definitions.eudc())
    assert eudc["duration_s"] == 400 and abs(eudc["length_km"] - 6.955) < 5e-4 and round(eudc["max_speed_kmh"], 9) == 120
    assert kinematics(cycle_definitions.nedc())["duration_s"] == 1180
    jp = cycle_definitions.jp1015()
    block = Cycle("10-mode", jp.time_s[159:295] - 159, jp.speed_mps[159:295], jp.grade_percent[159:295], "")
    k = kinematics(block)
    assert k["duration_s"] == 135 and round(k["length_km"], 3) == 0.664 and k["max_speed_kmh"] == 40
    assert round(k["mean_speed_kmh"], 1) == 17.7


def test_built_ece_agrees_with_advisor_where_advisor_follows_the_table():
    """ADVISOR's EUDC is the same table to its mph rounding (0.05 km/h)."""
    advisor = read_cycle_file(CYCLES / "sources" / "advisor" / "CYC_EUDC.mat")
    assert np.max(np.abs(advisor.speed_mps - cycle_definitions.eudc().speed_mps)) * 3.6 < 0.05


IMPORTED = [e for e in SHIPPED if "local_copy" in e.source]


@pytest.mark.parametrize("entry", IMPORTED, ids=lambda e: e.name)
def test_importing_the_source_gives_the_shipped_csv(entry, tmp_path):
    """`hevdp cycles import` of the verbatim source file writes the shipped CSV byte for byte."""
    pytest.importorskip("scipy.io")
    target = import_cycle(ROOT / entry.source["local_copy"], entry.name, tmp_path)
    assert target.read_bytes() == (CYCLES / entry.file).read_bytes()


def test_manhattan_agrees_with_advisor():
    pytest.importorskip("scipy.io")
    advisor = read_cycle_file(CYCLES / "sources" / "advisor" / "CYC_MANHATTAN.mat")
    shipped = read_cycle_file(CYCLES / "manhattan.csv")
    assert np.max(np.abs(advisor.speed_mps - shipped.speed_mps)) * 3.6 <= 5e-5


def test_advisor_trace_starting_after_zero_gets_a_first_sample(tmp_path):
    """As ADVISOR's CYC_*.m do: (t0 > 0) -> a sample at 0 s with the first speed; duration kept."""
    savemat = pytest.importorskip("scipy.io").savemat
    savemat(tmp_path / "x.mat", {"cyc_mph": np.array([[1.0, 0.0], [2.0, 1.0], [3.0, 0.0]])})
    c = read_cycle_file(tmp_path / "x.mat")
    assert list(c.time_s) == [0, 1, 2, 3] and c.speed_mps[0] == 0


def test_fastsim_csv(tmp_path):
    """FASTSim's cycSecs,cycMps,cycGrade: m/s, grade as a fraction -> percent."""
    p = tmp_path / "f.csv"
    p.write_text("\ufeffcycSecs,cycMps,cycGrade,cycRoadType\r\n0,0,0,0\r\n1,1.5,0.02,0\r\n2,0,0,0\r\n")
    c = read_cycle_file(p)
    assert np.allclose(c.speed_mps, [0, 1.5, 0]) and np.allclose(c.grade_percent, [0, 2, 0])


# ------------------------------------------------------------------ names

@pytest.mark.parametrize("alias,name", [("WLTC", "wltc_3b"), ("ftp", "ftp75"), ("OCC", "orange_county"),
                                        ("Braunschweig", "braunschweig"), ("la4", "udds")])
def test_names_and_aliases_in_any_case(alias, name, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert find_cycle(alias).resolve() == (CYCLES / f"{name}.csv").resolve()


def test_unknown_name_says_did_you_mean(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(CycleError, match=r"Did you mean braunschweig\?"):
        find_cycle("brunschweig")


def test_importable_cycle_says_how_to_get_it(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(CycleError, match=r"'sort1' is not shipped.*hevdp cycles import FILE --name sort1"):
        find_cycle("SORT1")


def test_cycles_list_and_info(tmp_path):
    r = cli("cycles", "list", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    lines = {line.split()[0]: line for line in r.stdout.splitlines()[1:]}
    for e in SHIPPED:
        assert lines[e.name].rstrip().endswith("shipped") and e.kind in lines[e.name], lines.get(e.name)
    assert lines["sort1"].rstrip().endswith("importable")
    r = cli("cycles", "info", "Wltc", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "NREL/fastsim" in r.stdout and ENTRIES["wltc_3b"].sha256 in r.stdout and "Apache-2.0" in r.stdout
    r = cli("cycles", "info", "nedcc", cwd=tmp_path)
    assert r.returncode == 2 and "Did you mean nedc" in r.stderr and "Traceback" not in r.stderr


def test_an_imported_library_cycle_is_listed_as_imported(tmp_path, monkeypatch):
    """hhddt is importable; once imported it is listed (and described) as imported."""
    from hevdp.cycle_listing import library_rows, provenance
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("HEVDP_HOME", str(tmp_path / "home"))
    src = tmp_path / "src.csv"
    src.write_text("time_s,speed_kmh\n0,0\n1,1\n2,0\n")
    target = import_cycle(src, "hhddt")
    rows = {r["name"]: r for r in library_rows()}
    assert rows["hhddt"]["status"] == "imported" and rows["hhddt"]["kind"] == "truck"
    assert provenance("hhddt", target)["status"] == "imported"


def test_list_marks_a_changed_shipped_file(tmp_path, monkeypatch):
    """A shipped name served by another folder's file is not reported as the shipped one."""
    from hevdp.cycle_listing import library_rows
    (tmp_path / "cycles").mkdir()
    (tmp_path / "cycles" / "udds.csv").write_text("time_s,speed_kmh\n0,0\n1,1\n2,0\n")
    monkeypatch.chdir(tmp_path)
    rows = {r["name"]: r for r in library_rows()}
    assert rows["udds"]["status"].startswith("imported (shadows") and rows["udds"]["duration_s"] == 2
    assert rows["hwfet"]["status"] == "shipped"


# ------------------------------------------------------------------ import guards

def test_import_refuses_a_device_and_a_fifo(tmp_path):
    """A symlink to /dev/zero or a FIFO: a clear error at once, not a hang or MemoryError."""
    (tmp_path / "zero.csv").symlink_to("/dev/zero")
    with pytest.raises(CycleError, match="not a regular file"):
        import_cycle(tmp_path / "zero.csv", "z", tmp_path / "out")
    os.mkfifo(tmp_path / "pipe.csv")
    with pytest.raises(CycleError, match="not a regular file"):
        import_cycle(tmp_path / "pipe.csv", "p", tmp_path / "out")


def test_import_refuses_an_oversized_file(tmp_path, monkeypatch):
    monkeypatch.setattr(cyc, "MAX_FILE_BYTES", 100)
    p = tmp_path / "big.csv"
    p.write_text("time_s,speed_kmh\n" + "".join(f"{i},1\n" for i in range(100)))
    with pytest.raises(CycleError, match="more than the 0 MiB|MiB a cycle file may have"):
        read_cycle_file(p)


def test_cli_import_of_dev_zero_exits_2(tmp_path):
    (tmp_path / "zero.csv").symlink_to("/dev/zero")
    r = cli("cycles", "import", str(tmp_path / "zero.csv"), "--name", "z", "--dest", str(tmp_path / "o"),
            cwd=tmp_path)
    assert r.returncode == 2 and "not a regular file" in r.stderr


@pytest.mark.parametrize("name", ["braunschweig", "BRAUNSCHWEIG"])
def test_import_refuses_a_name_an_earlier_folder_holds(name, tmp_path, monkeypatch):
    """The user folder comes after the bundled cycles: importing braunschweig there would never
    be used, so it is refused with the folder that wins."""
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("HEVDP_HOME", str(tmp_path / "home"))
    src = tmp_path / "src.csv"
    src.write_text("time_s,speed_kmh\n0,0\n1,1\n2,0\n")
    with pytest.raises(CycleError, match=r"already exists in .*cycles, which is searched before"):
        import_cycle(src, name)
    assert import_cycle(src, name, tmp_path / "cycles").parent == tmp_path / "cycles"   # ./cycles wins
    assert load_cycle(name).n_samples == 3


# ------------------------------------------------------------------ the library study's table

def test_library_table_picks_the_best_causal_strategy_and_orders_by_speed():
    from hevdp.studies.cycle_library import library_table, markdown
    base = {"feasible": True, "reason": "", "fuel_L": 1.0, "fuel_L_per_100km": 30.0, "length_km": 3.3,
            "energy_kWh_per_100km": 300.0, "battery_throughput_Ah": 33.0, "source_on_share": 0.5,
            "source_mean_power_on_kW": 50.0, "source_efficiency": 0.3}
    arch = pd.DataFrame([base | {"cycle": "braunschweig", "architecture": "series"},
                         base | {"cycle": "manhattan", "architecture": "series"},
                         {"cycle": "manhattan", "architecture": "parallel", "feasible": False,
                          "reason": "the vehicle cannot follow cycle manhattan: x"}])
    causal = pd.DataFrame({"cycle": ["manhattan"] * 3 + ["braunschweig"] * 2,
                           "strategy": ["dp", "thermostat", "ecms_const", "dp", "thermostat"],
                           "causal": [False, True, True, False, None],
                           "gap_to_optimum_pct": [0.0, 5.0, 2.5, 0.0, np.nan]})
    df = library_table(arch, causal)
    assert list(df["cycle"]) == ["manhattan", "manhattan", "braunschweig"]   # 11 km/h before 22.5 km/h
    assert list(df["architecture"][:2]) == ["series", "parallel"]            # the study's order
    assert df.iloc[2]["best_causal"] == "none feasible"
    row = df[(df["cycle"] == "manhattan") & (df["architecture"] == "series")].iloc[0]
    assert row["best_causal"] == "ecms_const" and row["best_causal_gap_pct"] == 2.5
    text = markdown(df)
    assert "| manhattan | 11.0 | parallel | infeasible (the vehicle cannot follow cycle manhattan)" in text
    assert "ecms_const | 2.50 |" in text


def test_kmh_list_is_read_only_when_named(tmp_path):
    """A headerless speed list (JRC wltp V_*.txt) is read with fmt='kmh-list' as km/h at 1 Hz;
    unnamed it is refused (a headerless file is never guessed), and a non-number is named."""
    p = tmp_path / "V_x.txt"
    p.write_text("0.0\t3.6\t7.2\n3.6 0.0\n")
    c = read_cycle_file(p, fmt="kmh-list")
    assert list(c.time_s) == [0, 1, 2, 3, 4] and np.allclose(c.speed_mps, [0, 1, 2, 1, 0])
    with pytest.raises(CycleError, match="no header line found"):
        read_cycle_file(p)
    with pytest.raises(CycleError, match="unknown cycle file format 'csv'"):
        read_cycle_file(p, fmt="csv")
    p.write_text("0.0 x 1\n")
    with pytest.raises(CycleError, match=r"line 1: 'x' is not a number"):
        read_cycle_file(p, fmt="kmh-list")


def test_cli_import_kmh_list(tmp_path):
    p = tmp_path / "V_x.txt"
    p.write_text("0 3.6 7.2 3.6 0\n")
    r = cli("cycles", "import", str(p), "--name", "x", "--format", "kmh-list", "--dest", str(tmp_path / "o"),
            cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "o" / "x.csv").read_text().startswith("time_s,speed_kmh\n0,0.0000\n1,3.6000\n")
