"""Fault tests of the inputs and outputs (docs/reliability.md, "Inputs and outputs"): hostile
scenario files and overrides, implausible cycles, output folders that must not mix or vanish,
resume that verifies every file of a finished case. Coarse grids and short cycles only."""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml

from hevdp.config.loader import load_scenario
from hevdp.errors import ConfigError, CycleError, InfeasibleError

from cli_harness import hevdp

ROOT = Path(__file__).resolve().parents[1]
BASE_VEHICLE = ROOT / "configs" / "vehicles" / "series_bus.yaml"
COARSE = ["--set", "solver.soc_step=0.01", "--set", "solver.current_step_A=20", "--set", "solver.method=dp"]


def write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


@pytest.fixture(scope="module")
def cycles120(tmp_path_factory) -> tuple[Path, Path]:
    """Two 120 s cuts of Braunschweig (the first and the second two minutes)."""
    d = np.loadtxt(ROOT / "cycles" / "braunschweig.csv", delimiter=",", skiprows=1)
    folder = tmp_path_factory.mktemp("cyc")
    out = []
    for i, name in enumerate(("bs_a", "bs_b")):
        part = d[120 * i: 120 * i + 121].copy()
        part[:, 0] -= part[0, 0]
        p = folder / f"{name}.csv"
        np.savetxt(p, part, delimiter=",", header="time_s,speed_kmh", comments="", fmt="%.4f")
        out.append(p)
    return out[0], out[1]


def scenario(tmp_path: Path, cycles, **extra) -> Path:
    sc = {"name": "rel_io", "vehicle": {"base": str(BASE_VEHICLE)}, "cycle": {"name": [str(c) for c in cycles]},
          "solver": {"method": "dp", "soc_step": 0.01, "current_step_A": 20}, "output": {"plots": False}}
    sc.update(extra)
    return write(tmp_path / "sc.yaml", yaml.safe_dump(sc))


# ------------------------------------------------------------------ 5: inf / NaN
@pytest.mark.parametrize("key", ["vehicle.battery.mass_kg_ref", "solver.current_max_A", "vehicle.body.mass_kg",
                                 "solver.terminal_penalty"])
@pytest.mark.parametrize("value", [".inf", "-.inf", ".nan"])
def test_non_finite_values_rejected(key, value):
    with pytest.raises(ConfigError) as exc:
        load_scenario(ROOT / "configs" / "reference.yaml", [f"{key}={value}"])
    assert key in str(exc.value) and "finite" in str(exc.value)


def test_non_finite_in_a_list_rejected():
    with pytest.raises(ConfigError, match=r"study\.costs\.hours_per_year\.1"):
        load_scenario(ROOT / "configs" / "reference.yaml", ["study.costs.hours_per_year=[2000, .nan]"])


@pytest.mark.parametrize("key", ["vehicle.battery.mass_kg_ref", "solver.current_max_A"])
def test_cli_inf_exit_2_naming_the_key(key):
    r = hevdp("validate", "configs/reference.yaml", "--set", f"{key}=.inf")
    assert r.returncode == 2, r.stderr
    assert key in r.stderr and "Traceback" not in r.stderr


def test_huge_current_limit_rejected():
    with pytest.raises(ConfigError, match="solver.current_max_A"):
        load_scenario(ROOT / "configs" / "reference.yaml", ["solver.current_max_A=1e308"])


def test_nan_result_is_a_failure_not_a_success(tmp_path, cycles120):
    """A case whose trajectory or summary has NaN in a physical column fails with a message."""
    from hevdp.runner import sweep

    ls = load_scenario(scenario(tmp_path, cycles120[:1]))

    def nan_case(case, base_dir):
        traj = pd.DataFrame({"time_s": [0.0, 1.0], "soc": [0.85, np.nan]})
        return {"cycle": "x", "fuel_L": 1.0, "feasible": True}, traj

    summary, failures = sweep.run_cases(ls, sweep.expand(ls), nan_case, tmp_path / "out", 1,
                                        lambda m, f: None, lambda m: None)
    assert summary.empty and len(failures) == 1
    assert "soc" in failures[0][1] and "NaN" in failures[0][1]


# ------------------------------------------------------------------ 6: YAML bombs
BOMB = """\
a: &a ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]
b: &b [*a,*a,*a,*a,*a,*a,*a,*a,*a]
c: &c [*b,*b,*b,*b,*b,*b,*b,*b,*b]
d: &d [*c,*c,*c,*c,*c,*c,*c,*c,*c]
e: &e [*d,*d,*d,*d,*d,*d,*d,*d,*d]
f: &f [*e,*e,*e,*e,*e,*e,*e,*e,*e]
g: &g [*f,*f,*f,*f,*f,*f,*f,*f,*f]
h: &h [*g,*g,*g,*g,*g,*g,*g,*g,*g]
name: *h
"""


def test_alias_bomb_fast_and_short(tmp_path):
    p = write(tmp_path / "bomb.yaml", BOMB)
    t0 = time.perf_counter()
    r = hevdp("validate", str(p), timeout=60)
    assert r.returncode == 2
    assert time.perf_counter() - t0 < 20
    assert len(r.stderr) < 1000 and "bomb.yaml" in r.stderr and "alias" in r.stderr


def test_small_bomb_echo_is_truncated(tmp_path):
    """Few enough nodes to pass the expansion limit, but the echoed value stays short."""
    text = 'a: &a ["' + "x" * 200 + '"]\nb: &b [*a,*a,*a,*a,*a,*a,*a,*a]\nc: &c [*b,*b,*b,*b,*b,*b,*b,*b]\nname: *c\n'
    p = write(tmp_path / "small_bomb.yaml", text)
    r = hevdp("validate", str(p))
    assert r.returncode == 2 and "Traceback" not in r.stderr and "name: input should be a valid string" in r.stderr
    assert len(r.stderr) < 2000 and max(len(line) for line in r.stderr.splitlines()) < 300, r.stderr


def test_set_value_bomb_and_duplicate_rejected():
    levels = ["&a [1,1,1,1,1,1,1,1,1,1]"] + [f"&{b} [{','.join(['*' + a] * 10)}]" for a, b in zip("abcd", "bcde")]
    with pytest.raises(ConfigError, match="alias"):
        load_scenario(ROOT / "configs" / "reference.yaml", [f"sweep.objective.beta=[{', '.join(levels)}]"])
    with pytest.raises(ConfigError, match="duplicate key 'iterations'"):
        load_scenario(ROOT / "configs" / "reference.yaml", ["solver={iterations: 2, iterations: 3}"])


def test_recursive_alias_rejected(tmp_path):
    p = write(tmp_path / "rec.yaml", "name: x\nsweep: &s {a: *s}\n")
    with pytest.raises(ConfigError, match="rec.yaml.*alias"):
        load_scenario(p)


def test_file_size_limit(tmp_path):
    p = write(tmp_path / "big.yaml", "name: x\n" + "# padding\n" * 200_000)
    with pytest.raises(ConfigError, match="big.yaml.*larger than"):
        load_scenario(p)


# ------------------------------------------------------------------ 10: duplicate keys
def test_duplicate_key_names_file_key_and_lines(tmp_path):
    p = write(tmp_path / "dup.yaml", "name: x\nsolver:\n  iterations: 2\nstudy:\n  soc0: 0.8\nsolver:\n  iterations: 3\n")
    with pytest.raises(ConfigError) as exc:
        load_scenario(p)
    msg = str(exc.value)
    assert "dup.yaml" in msg and "'solver'" in msg and "line 2" in msg and "line 6" in msg


def test_duplicate_nested_key_in_base_file(tmp_path):
    base = write(tmp_path / "veh.yaml", "battery:\n  capacity_Ah: 40\n  capacity_Ah: 60\n")
    p = write(tmp_path / "sc.yaml", f"name: x\nvehicle:\n  base: {base}\n")
    with pytest.raises(ConfigError, match=r"veh.yaml.*'capacity_Ah'.*line 2.*line 3"):
        load_scenario(p)


def test_merge_keys_still_override(tmp_path):
    text = "name: x\nsolver:\n  <<: {soc_step: 0.01, iterations: 2}\n  iterations: 3\n"
    p = write(tmp_path / "m.yaml", text)
    assert load_scenario(p).scenario.solver.iterations == 3


# ------------------------------------------------------------------ 9: tracebacks
def test_non_utf8_scenario_names_the_file(tmp_path):
    p = tmp_path / "latin.yaml"
    p.write_bytes("name: caf\xe9\n".encode("latin-1"))
    r = hevdp("validate", str(p))
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert "latin.yaml" in r.stderr and "UTF-8" in r.stderr


def test_out_is_a_file_refused_before_solving(tmp_path, cycles120):
    target = write(tmp_path / "afile", "x")
    r = hevdp("run", str(scenario(tmp_path, cycles120[:1])), "--out", str(target), "--quiet",
              "--set", "solver.soc_step=1e-4")  # a slow solve: the refusal must come first
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert "afile" in r.stderr and "not a folder" in r.stderr
    assert target.read_text() == "x"


@pytest.mark.skipif(os.geteuid() == 0, reason="root can write into any folder")
def test_out_not_writable_refused(tmp_path, cycles120):
    d = tmp_path / "ro"
    d.mkdir()
    d.chmod(0o500)
    r = hevdp("run", str(scenario(tmp_path, cycles120[:1])), "--out", str(d / "x"), "--quiet")
    assert r.returncode == 2 and "not writable" in r.stderr


def test_unwritable_folder_message(tmp_path, monkeypatch):
    """The same check as test_out_not_writable_refused where tests run as root."""
    from hevdp.errors import InputError
    from hevdp.io import outdir
    monkeypatch.setattr(outdir.os, "access", lambda path, mode: False)
    with pytest.raises(InputError, match=r"--out .*x: .* is not writable"):
        outdir.writable_dir(tmp_path / "x")


def test_plot_models_out_file(tmp_path):
    target = write(tmp_path / "afile", "x")
    r = hevdp("plot", "models", "--out", str(target))
    assert r.returncode == 2 and "Traceback" not in r.stderr and "afile" in r.stderr


# ------------------------------------------------------------------ 8: outputs that mix or vanish
@pytest.mark.parametrize("name", ["..", ".", "-x", "a/b", "a\\b", "x..y", ".hidden"])
def test_scenario_name_validated(name):
    with pytest.raises(ConfigError, match="name"):
        load_scenario(ROOT / "configs" / "reference.yaml", [f"name={name}"])


def test_cli_set_name_dotdot(tmp_path):
    r = hevdp("validate", "configs/reference.yaml", "--set", "name=..")
    assert r.returncode == 2 and "name" in r.stderr


def test_case_id_covers_the_whole_case(tmp_path, cycles120):
    from hevdp.runner.sweep import expand
    p = scenario(tmp_path, cycles120[:1])
    a = expand(load_scenario(p))
    b = expand(load_scenario(p, ["vehicle.battery.capacity_Ah=60"]))
    c = expand(load_scenario(p, ["name=other", "description=cosmetic", "output.plots=true"]))
    assert a[0].case_id != b[0].case_id
    assert a[0].case_id == c[0].case_id and a[0].fingerprint == c[0].fingerprint


def test_fingerprint_includes_source_digest(tmp_path, cycles120, monkeypatch):
    from hevdp.runner import fingerprints, sweep
    pkg = tmp_path / "pkg"
    (pkg / "dp").mkdir(parents=True)
    write(pkg / "__init__.py", "")
    write(pkg / "dp" / "engine.py", "X = 1\n")
    write(pkg / "table.csv", "a,b\n1,2\n")
    d1 = fingerprints.source_digest(pkg)
    write(pkg / "dp" / "engine.py", "X = 2\n")
    d2 = fingerprints.source_digest(pkg)
    write(pkg / "table.csv", "a,b\n1,3\n")
    d3 = fingerprints.source_digest(pkg)
    assert len({d1, d2, d3}) == 3
    ls = load_scenario(scenario(tmp_path, cycles120[:1]))
    before = sweep.expand(ls)[0].fingerprint
    monkeypatch.setattr(fingerprints, "source_digest", lambda root=None: "edited")
    assert sweep.expand(ls)[0].fingerprint != before


def _row_ids(out: Path) -> set[str]:
    return {p.stem.split("=", 1)[1] for p in (out / "rows").glob("case=*.parquet")}


def test_output_folder_holds_one_scenario(tmp_path, cycles120):
    """A failing variant into a folder keeps the results there; a different scenario is refused
    (exit 2, before solving) unless --force, which replaces the folder; more cycles of the same
    scenario go into the same folder."""
    a, b = cycles120
    sc = scenario(tmp_path, [a, b])
    out = tmp_path / "out"
    r = hevdp("run", str(sc), "--out", str(out), "--quiet", "--cycle", str(a))
    assert r.returncode == 0, r.stderr
    first = (out / "summary.parquet").read_bytes()
    assert len(pd.read_parquet(out / "summary.parquet")) == 1
    # a failing --set variant: refused, the summary is untouched
    r = hevdp("run", str(sc), "--out", str(out), "--quiet", "--set", "vehicle.battery.capacity_Ah=5")
    assert r.returncode == 2 and "different scenario" in r.stderr and "--force" in r.stderr
    assert (out / "summary.parquet").read_bytes() == first
    # the other cycle of the same scenario joins the folder (the cosmetic name may differ)
    r = hevdp("run", str(sc), "--out", str(out), "--quiet", "--cycle", str(b), "--set", "description=again")
    assert r.returncode == 0, r.stderr
    s = pd.read_parquet(out / "summary.parquet")
    assert len(s) == 2 and len(list((out / "cases").iterdir())) == 2
    # a failing variant with --force leaves the old folder as it was
    before = {p.relative_to(out) for p in out.rglob("*")}
    r = hevdp("run", str(sc), "--out", str(out), "--quiet", "--force", "--set", "vehicle.battery.capacity_Ah=5")
    assert r.returncode == 3, r.stderr  # infeasible
    assert {p.relative_to(out) for p in out.rglob("*")} == before
    # a feasible variant with --force replaces the whole folder
    r = hevdp("run", str(sc), "--out", str(out), "--quiet", "--force", "--cycle", str(a),
              "--set", "vehicle.battery.capacity_Ah=60")
    assert r.returncode == 0, r.stderr
    s = pd.read_parquet(out / "summary.parquet")
    assert len(s) == 1 and len(list((out / "cases").iterdir())) == 1 and len(_row_ids(out)) == 1
    assert not list(tmp_path.glob(".out.*"))  # no staging folder left behind


def test_non_hevdp_folder_refused(tmp_path, cycles120):
    out = tmp_path / "mine"
    out.mkdir()
    write(out / "notes.txt", "precious")
    for force in ([], ["--force"]):  # --force replaces only hevdp output folders
        r = hevdp("run", str(scenario(tmp_path, cycles120[:1])), "--out", str(out), "--quiet", *force)
        assert r.returncode == 2 and "not an hevdp output folder" in r.stderr
        assert (out / "notes.txt").read_text() == "precious"


def test_folder_of_an_older_hevdp_is_recognised(tmp_path, cycles120):
    """A folder without scenario.yaml is recognised by the scenario in its summary.parquet."""
    from hevdp.errors import InputError
    from hevdp.io.outdir import check_output
    from hevdp.io.parquet import write_parquet
    ls = load_scenario(scenario(tmp_path, cycles120[:1]))
    out = tmp_path / "old"
    write_parquet(pd.DataFrame({"fuel_L": [1.0]}), out / "summary.parquet", ls.to_yaml())
    assert check_output(out, ls.scenario) is False
    other = load_scenario(scenario(tmp_path, cycles120[:1]), ["objective.kind=cost"]).scenario
    with pytest.raises(InputError, match="different scenario"):
        check_output(out, other)
    assert check_output(out, other, force=True) is True


def test_resume_verifies_every_file(tmp_path, cycles120):
    from hevdp.studies.reference import run_reference
    from hevdp.runner.sweep import expand
    ls = load_scenario(scenario(tmp_path, cycles120))
    out = tmp_path / "out"
    run_reference(ls, out, None, lambda m, f: None, lambda m: None, jobs=1)
    ids = [c.case_id for c in expand(ls)]
    parts = [out / "cases" / f"case={i}" / "part.parquet" for i in ids]
    stamps = [p.stat().st_mtime_ns for p in parts]
    parts[0].unlink()                                   # a missing trajectory
    parts[1].write_bytes(parts[1].read_bytes()[:100])   # a truncated one
    warnings: list[str] = []
    run_reference(ls, out, None, lambda m, f: None, warnings.append, jobs=1)
    assert not any("already done" in w for w in warnings)
    for p in parts:
        assert len(pd.read_parquet(p)) == 120
    # untouched files are skipped on the next resume
    stamps = [p.stat().st_mtime_ns for p in parts]
    warnings.clear()
    run_reference(ls, out, None, lambda m, f: None, warnings.append, jobs=1)
    assert any("2 of 2 cases already done" in w for w in warnings)
    assert stamps == [p.stat().st_mtime_ns for p in parts]


# ------------------------------------------------------------------ 11: cycles import
def _trace(tmp_path: Path, speeds_kmh, name="t.csv") -> Path:
    lines = ["time_s,speed_kmh"] + [f"{i},{v}" for i, v in enumerate(speeds_kmh)]
    return write(tmp_path / name, "\n".join(lines) + "\n")


def test_import_rejects_implausible_speed(tmp_path):
    from hevdp.cycles import import_cycle
    with pytest.raises(CycleError, match=r"t.csv: line 4: speed 1e\+308 km/h .*300 km/h"):
        import_cycle(_trace(tmp_path, [0, 0, 1e308, 0]), "fast", tmp_path / "d")


def test_import_rejects_implausible_acceleration(tmp_path):
    from hevdp.cycles import import_cycle
    with pytest.raises(CycleError, match=r"line 5: acceleration 27.8 m/s.*10 m/s"):
        import_cycle(_trace(tmp_path, [0, 0, 0, 100, 100]), "jump", tmp_path / "d")
    with pytest.raises(CycleError, match=r"deceleration"):
        import_cycle(_trace(tmp_path, list(range(0, 100, 9)) + [0]), "stop", tmp_path / "d")  # 2.5 m/s^2 up


def test_import_rejects_dash_name(tmp_path):
    r = hevdp("cycles", "import", str(ROOT / "cycles" / "manhattan.csv"), "--name=-x", "--dest", str(tmp_path))
    assert r.returncode == 2 and "invalid cycle name" in r.stderr
    assert not list(tmp_path.iterdir())


# ------------------------------------------------------------------ 12: smaller ones
def test_echoed_text_keeps_colons(tmp_path):
    p = write(tmp_path / "e.yaml", 'name: x\ndescription: "a :x: b :thumbs_up:"\n')
    r = hevdp("validate", str(p))
    assert r.returncode == 0 and ":x:" in r.stdout and ":thumbs_up:" in r.stdout
    p = write(tmp_path / "e2.yaml", 'name: x\nsolver:\n  method: ":x:"\n')
    r = hevdp("validate", str(p))
    assert r.returncode == 2 and ":x:" in r.stderr


def test_missing_base_names_vehicle_base(tmp_path):
    p = write(tmp_path / "sc.yaml", "name: x\nvehicle:\n  base: nope.yaml\n")
    with pytest.raises(ConfigError, match=r"sc.yaml: vehicle.base: .*nope.yaml.*not found"):
        load_scenario(p)


@pytest.mark.parametrize("sets", [["study.soc_final=0.95", "study.soc_max=0.9"],
                                  ["study.soc_final=0.05", "study.soc_min=0.1", "study.soc0=0.5"]])
def test_soc_final_outside_bounds_at_validation(sets):
    with pytest.raises(ConfigError, match="soc_final"):
        load_scenario(ROOT / "configs" / "reference.yaml", sets)


def test_unreachable_final_soc_reason(tmp_path, cycles120):
    """0.85 -> 0.3 in 120 s cannot be reached: the reason says so, not 'battery limits'."""
    from hevdp.studies.reference import reference_case
    from hevdp.runner.sweep import expand
    ls = load_scenario(scenario(tmp_path, cycles120[:1]), ["study.soc_final=0.3"])
    with pytest.raises(InfeasibleError) as exc:
        reference_case(expand(ls)[0], ls.base_dir)
    msg = str(exc.value)
    assert "battery limits" not in msg
    assert "final state of charge 0.3" in msg and "reachable" in msg
