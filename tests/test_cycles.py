"""Tests of the driving-cycle layer (hevdp.cycles): Table 6.1 characteristics, input formats,
validation messages, resampling, repetitions, search path and import."""

from __future__ import annotations

import os
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest

from hevdp.cycles import (
    Cycle,
    cycle_search_path,
    find_cycle,
    import_cycle,
    kinematics,
    list_cycles,
    load_cycle,
    read_cycle_file,
    user_cycle_dir,
)
from hevdp.errors import CycleError, InputError

PROJECT = Path(__file__).resolve().parents[1]
MPH_TO_KMH = 1.609344

# Thesis Table 6.1: duration s, length km, mean km/h, max km/h, idle s.
TABLE_6_1 = {
    "braunschweig": dict(duration_s=1740, length_km=10.9, mean_speed_kmh=22.5,
                         max_speed_kmh=58.2, idle_time_s=442),
    "manhattan": dict(duration_s=1089, length_km=3.3, mean_speed_kmh=11.0,
                      max_speed_kmh=40.5, idle_time_s=374),
    "orange_county": dict(duration_s=1909, length_km=10.5, mean_speed_kmh=19.8,
                          max_speed_kmh=65.4, idle_time_s=407),
}
ROWS = [(cycle, key) for cycle, row in TABLE_6_1.items() for key in row
        if (cycle, key) != ("manhattan", "idle_time_s")]  # see test_manhattan_idle_time


@pytest.fixture(autouse=True)
def _isolated_user_dir(tmp_path, monkeypatch):
    """Keep the user's own cycle folder out of every test."""
    monkeypatch.setenv("HEVDP_HOME", str(tmp_path / "home"))


def write(path: Path, text: str) -> Path:
    """Write ``text`` to ``path`` and return the path."""
    path.write_text(text)
    return path


def load_published(name: str) -> Cycle:
    """A Table 6.1 cycle at 1 s; Orange County is skipped when it is not in the search path."""
    try:
        find_cycle(name)
    except CycleError as exc:
        pytest.skip(f"{name} is not shipped with the project; set HEVDP_CYCLE_PATH to a folder "
                    f"with {name}.csv to run this test ({exc})")
    return load_cycle(name)


def bcdc_source() -> Path:
    """The verbatim DriveCAT Braunschweig file from the shared data folder, or skip."""
    folders = [PROJECT.parent / "shared" / "cycles"]
    folders += [Path(p) for p in os.environ.get("HEVDP_CYCLE_PATH", "").split(os.pathsep) if p]
    for folder in folders:
        if (folder / "raw" / "bcdc.csv").is_file():
            return folder / "raw" / "bcdc.csv"
    pytest.skip("raw/bcdc.csv (shared cycle folder) not found")


# ----------------------------------------------------------------------------- Table 6.1

@pytest.mark.parametrize("name, key", ROWS)
def test_table_6_1_characteristics(name, key):
    """Every Table 6.1 kinematic value is reproduced within 2 %."""
    assert kinematics(load_published(name))[key] == pytest.approx(TABLE_6_1[name][key], rel=0.02)


def test_manhattan_idle_time():
    """Known deviation: the Manhattan trace idles 394 s, the thesis says 374 s.

    The trace ends with a 20-s stop (t = 1070 ... 1089 s, see cycles/PROVENANCE.md); the thesis
    apparently leaves that trailing stop out. Check exactly that explanation: the full idle time
    is 394 s and the idle time without the trailing stop is within 2 % of 374 s.
    """
    cycle = load_cycle("manhattan")
    idle = kinematics(cycle)["idle_time_s"]
    moving = np.flatnonzero(cycle.speed_mps * 3.6 >= 0.1)
    trailing_stop_s = (cycle.n_samples - 1 - moving[-1]) * cycle.dt_s
    assert idle == 394
    assert trailing_stop_s == 20
    assert idle - trailing_stop_s == pytest.approx(374, rel=0.02)


# ----------------------------------------------------------------------------- formats

def test_drivecat_matches_shipped_braunschweig(tmp_path):
    """The DriveCAT source gives the shipped speeds except the two corrected samples."""
    copy = tmp_path / "bcdc.csv"
    shutil.copyfile(bcdc_source(), copy)
    raw = read_cycle_file(copy)
    shipped = read_cycle_file(PROJECT / "cycles" / "braunschweig.csv")
    np.testing.assert_array_equal(raw.time_s, shipped.time_s)
    diff_kmh = np.abs(raw.speed_mps - shipped.speed_mps) * 3.6
    corrected = np.flatnonzero(diff_kmh > 5e-5)
    assert raw.time_s[corrected].tolist() == [1355, 1424]
    assert shipped.speed_mps[corrected] * 3.6 == pytest.approx([2.98 * MPH_TO_KMH,
                                                                27.1 * MPH_TO_KMH], abs=5e-5)


def test_drivecat_with_description_lines(tmp_path):
    """EPA files may have description lines before the header; they are skipped."""
    path = write(tmp_path / "epa.csv", 'EPA schedule\nSample period: 1 s\n'
                 '"Test Time, secs","Target Speed, mph"\n0,0\n1,10\n2,0\n')
    cycle = read_cycle_file(path)
    assert cycle.speed_mps.tolist() == pytest.approx([0, 4.4704, 0])
    assert cycle.name == "epa"


@pytest.mark.parametrize("column, factor", [("speed_kmh", 1 / 3.6), ("speed_mps", 1.0),
                                            ("speed_mph", 0.44704)])
def test_plain_csv_units_and_extra_columns(tmp_path, column, factor):
    """Any one speed column is converted to m/s; unknown columns are ignored; time is shifted
    to start at 0 s."""
    path = write(tmp_path / "c.csv", f"note,time_s,{column},grade_percent\n"
                                     "a,10,0,1.5\nb,11,5,-2\nc,12,0,0\n")
    cycle = read_cycle_file(path, name="route")
    assert cycle.name == "route"
    assert cycle.time_s.tolist() == [0, 1, 2]
    assert cycle.speed_mps.tolist() == pytest.approx([0, 5 * factor, 0])
    assert cycle.grade_percent.tolist() == [1.5, -2, 0]


def test_grade_defaults_to_zero():
    """Without a grade column the grade is all zeros."""
    cycle = load_cycle("braunschweig")
    assert cycle.grade_percent.shape == cycle.speed_mps.shape
    assert not cycle.grade_percent.any()


def test_mat_file(tmp_path):
    """An ADVISOR .mat with cyc_mph (time s, speed mph) is read and imported."""
    savemat = pytest.importorskip("scipy.io").savemat
    mph = np.array([0.0, 5.0, 12.5, 3.0, 0.0])
    savemat(tmp_path / "CYC_TEST.mat", {"cyc_mph": np.column_stack([np.arange(5.0), mph])})
    cycle = read_cycle_file(tmp_path / "CYC_TEST.mat")
    assert cycle.speed_mps == pytest.approx(mph * 0.44704)
    target = import_cycle(tmp_path / "CYC_TEST.mat", "test_route", dest_dir=tmp_path / "out")
    assert target.read_text().splitlines()[:3] == ["time_s,speed_kmh", "0,0.0000", "1,8.0467"]
    assert read_cycle_file(target).speed_mps == pytest.approx(cycle.speed_mps, abs=5e-5 / 3.6)


def test_mat_without_variable(tmp_path):
    """A .mat without cyc_mph names the variables it has."""
    savemat = pytest.importorskip("scipy.io").savemat
    savemat(tmp_path / "x.mat", {"speed": np.zeros((3, 2))})
    with pytest.raises(CycleError, match=r"x\.mat: no variable cyc_mph \(variables found: speed\)"):
        read_cycle_file(tmp_path / "x.mat")


def test_mat_wrong_shape(tmp_path):
    """cyc_mph must be N x 2."""
    savemat = pytest.importorskip("scipy.io").savemat
    savemat(tmp_path / "x.mat", {"cyc_mph": np.zeros((2, 5))})
    with pytest.raises(CycleError, match=r"shape 2 x 5; expected N x 2"):
        read_cycle_file(tmp_path / "x.mat")


def test_mat_without_scipy(tmp_path, monkeypatch):
    """Without scipy a .mat file gives an install hint, not an ImportError."""
    monkeypatch.setitem(sys.modules, "scipy.io", None)
    path = write(tmp_path / "x.mat", "MATLAB 5.0 MAT-file")
    with pytest.raises(CycleError, match=r"x\.mat: .*pip install hevdp\[mat\]"):
        read_cycle_file(path)


def test_damaged_mat(tmp_path):
    """A file that scipy cannot parse gives a CycleError."""
    pytest.importorskip("scipy.io")
    path = write(tmp_path / "x.mat", "not a matlab file at all")
    with pytest.raises(CycleError, match=r"x\.mat: cannot read as a MATLAB file"):
        read_cycle_file(path)


# ----------------------------------------------------------------------------- validation

MALFORMED = {
    "empty": ("", r"bad\.csv: file is empty"),
    "blank": ("\n  \n", r"bad\.csv: file is empty"),
    "header only": ("time_s,speed_kmh\n", r"bad\.csv: no data rows after the header \(line 1\)"),
    "one sample": ("time_s,speed_kmh\n0,0\n", r"bad\.csv: only 1 sample \(line 2\); .* at least 2"),
    "nan": ("time_s,speed_kmh\n0,0\n1,nan\n", r"bad\.csv: NaN in column speed_kmh at line 3"),
    "inf": ("time_s,speed_kmh\n0,0\n1,inf\n",
            r"bad\.csv: infinite value in column speed_kmh at line 3"),
    "non-numeric": ("time_s,speed_kmh\n0,0\n1,fast\n",
                    r"bad\.csv: line 3: non-numeric value 'fast' in column speed_kmh"),
    "missing value": ("time_s,speed_kmh\n0,0\n1,\n",
                      r"bad\.csv: line 3: missing value in column speed_kmh"),
    "short row": ("time_s,speed_kmh\n0,0\n1\n",
                  r"bad\.csv: line 3: expected at least 2 fields, found 1"),
    "negative speed": ("time_s,speed_kmh\n0,0\n1,-3.2\n",
                       r"bad\.csv: line 3: speed is negative \(-3\.2 km/h\)"),
    "negative mph": ("time_s,speed_mph\n0,0\n1,-1\n", r"line 3: speed is negative \(-1 mph\)"),
    "repeated time": ("time_s,speed_kmh\n0,0\n1,1\n1,2\n",
                      r"bad\.csv: time is not increasing at line 4 \(t=1\.0 after t=1\.0\)"),
    "decreasing time": ("time_s,speed_kmh\n0,0\n2,1\n1,2\n",
                        r"time is not increasing at line 4 \(t=1\.0 after t=2\.0\)"),
    "steep grade": ("time_s,speed_kmh,grade_percent\n0,0,0\n1,1,31\n",
                    r"bad\.csv: line 3: grade 31 % is outside \[-30, 30\] %"),
    "no speed": ("time_s,velocity\n0,0\n1,1\n", r"bad\.csv: line 1: no speed column; expected "
                 r"one of speed_kmh, speed_mps, speed_mph"),
    "two speeds": ("time_s,speed_kmh,speed_mps\n0,0,0\n1,3.6,1\n",
                   r"more than one speed column \(speed_kmh, speed_mps\)"),
    "no header": ("0,0\n1,1\n", r"bad\.csv: no header line found \(first line: '0,0'\)"),
    "drivecat nan": ('"Test Time, secs","Target Speed, mph"\n0,0\n1,NaN\n',
                     r'NaN in column "Target Speed, mph" at line 3'),
}


@pytest.mark.parametrize("text, message", MALFORMED.values(), ids=MALFORMED.keys())
def test_malformed_input(tmp_path, text, message):
    """Each malformed file raises CycleError naming the file and the problem."""
    path = write(tmp_path / "bad.csv", text)
    with pytest.raises(CycleError, match=message):
        read_cycle_file(path)


def test_cycle_error_is_input_error():
    """The CLI turns InputError into a message and exit code 2."""
    assert issubclass(CycleError, InputError)


def test_not_utf8(tmp_path):
    """Binary garbage is reported, not decoded into nonsense."""
    path = tmp_path / "bad.csv"
    path.write_bytes(b"\xff\xfe\x00\x81binary")
    with pytest.raises(CycleError, match=r"bad\.csv: not a UTF-8 text file"):
        read_cycle_file(path)


@pytest.mark.parametrize("kwargs, message", [
    (dict(dt_s=0), r"time step must be a positive number of seconds, got 0"),
    (dict(dt_s=float("nan")), r"time step must be a positive"),
    (dict(dt_s=5000.0), r"time step 5000 s is longer than the cycle \(1089 s\)"),
    (dict(repetitions=0), r"repetitions must be a whole number >= 1, got 0"),
    (dict(repetitions=1.5), r"repetitions must be a whole number"),
])
def test_bad_load_options(kwargs, message):
    """Bad time steps and repetition counts raise CycleError."""
    with pytest.raises(CycleError, match=message):
        load_cycle("manhattan", **kwargs)


def test_kinematics_needs_uniform_samples(tmp_path):
    """kinematics() refuses a raw non-uniform trace instead of miscounting idle time."""
    cycle = read_cycle_file(write(tmp_path / "c.csv", "time_s,speed_kmh\n0,0\n1,5\n3,0\n"))
    with pytest.raises(CycleError, match=r"not uniformly sampled; load it with load_cycle"):
        kinematics(cycle)


# ----------------------------------------------------------------------------- resampling

def test_resample_non_uniform(tmp_path):
    """A non-uniform trace starting at t = 5 s is shifted to 0 and interpolated linearly."""
    # speed = t m/s and grade = 2 t % (t from the shifted start), so interpolation is exact
    path = write(tmp_path / "c.csv", "time_s,speed_mps,grade_percent\n"
                                     "5,0,0\n5.5,0.5,1\n7,2,4\n8.5,3.5,7\n9.2,4.2,8.4\n")
    cycle = load_cycle(str(path), dt_s=1.0)
    assert cycle.time_s.tolist() == [0, 1, 2, 3, 4]
    assert cycle.speed_mps == pytest.approx([0, 1, 2, 3, 4])
    assert cycle.grade_percent == pytest.approx([0, 2, 4, 6, 8])
    assert cycle.dt_s == 1.0 and cycle.n_samples == 5


def test_resample_finer_step():
    """dt = 0.5 s on a 1 Hz trace adds the midpoints and keeps the original samples."""
    base = load_cycle("braunschweig")
    fine = load_cycle("braunschweig", dt_s=0.5)
    assert fine.n_samples == 2 * base.n_samples - 1
    assert fine.time_s[-1] == base.time_s[-1]
    np.testing.assert_allclose(fine.speed_mps[::2], base.speed_mps)
    np.testing.assert_allclose(fine.speed_mps[1::2],
                               0.5 * (base.speed_mps[1:] + base.speed_mps[:-1]))
    assert kinematics(fine)["length_km"] == pytest.approx(kinematics(base)["length_km"])


def test_uniform_file_is_not_changed():
    """A 1 Hz file loaded at 1 s keeps its samples exactly."""
    raw = read_cycle_file(PROJECT / "cycles" / "manhattan.csv")
    cycle = load_cycle("manhattan")
    np.testing.assert_array_equal(cycle.speed_mps, raw.speed_mps)
    np.testing.assert_array_equal(cycle.time_s, np.arange(1090.0))


def test_repetitions():
    """Three repetitions share their joint samples; time stays uniform."""
    one = load_cycle("manhattan")
    three = load_cycle("manhattan", repetitions=3)
    assert three.n_samples == 3 * (one.n_samples - 1) + 1
    np.testing.assert_array_equal(three.time_s, np.arange(three.n_samples) * 1.0)
    np.testing.assert_array_equal(three.speed_mps[1089:2179], one.speed_mps)
    k1, k3 = kinematics(one), kinematics(three)
    assert k3["duration_s"] == 3 * k1["duration_s"]
    assert k3["length_km"] == pytest.approx(3 * k1["length_km"])
    assert k3["max_speed_kmh"] == k1["max_speed_kmh"]


# ----------------------------------------------------------------------------- search and import

def test_search_path_order(tmp_path, monkeypatch):
    """./cycles, bundled, HEVDP_CYCLE_PATH folders, user folder; existing and deduplicated."""
    work, extra = tmp_path / "work", tmp_path / "extra"
    (work / "cycles").mkdir(parents=True)
    extra.mkdir()
    user_cycle_dir().mkdir(parents=True)
    monkeypatch.chdir(work)
    monkeypatch.setenv("HEVDP_CYCLE_PATH",
                       os.pathsep.join([str(extra), str(tmp_path / "missing"), "", str(extra)]))
    assert cycle_search_path() == [(work / "cycles").resolve(), (PROJECT / "cycles").resolve(),
                                   extra.resolve(), user_cycle_dir().resolve()]


def test_user_cycle_dir(tmp_path, monkeypatch):
    """HEVDP_HOME decides the user folder; without it ~/.local/share/hevdp/cycles."""
    assert user_cycle_dir() == tmp_path / "home" / "cycles"
    monkeypatch.delenv("HEVDP_HOME")
    assert user_cycle_dir() == Path.home() / ".local" / "share" / "hevdp" / "cycles"


def test_first_folder_wins(tmp_path, monkeypatch):
    """A name in an earlier folder shadows the same name later in the search path."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "cycles").mkdir()
    local = write(tmp_path / "cycles" / "manhattan.csv", "time_s,speed_kmh\n0,0\n1,1\n")
    assert find_cycle("manhattan") == local.resolve()
    assert dict(list_cycles())["manhattan"] == local.resolve()
    assert dict(list_cycles())["braunschweig"] == (PROJECT / "cycles" / "braunschweig.csv")


def test_find_cycle_by_path(tmp_path):
    """An existing file is used as-is, whatever its name."""
    path = write(tmp_path / "my trace.txt", "time_s,speed_kmh\n0,0\n1,1\n")
    assert find_cycle(str(path)) == path


def test_unknown_cycle_lists_folders_and_names(tmp_path, monkeypatch):
    """An unknown name lists the searched folders and the available cycles."""
    monkeypatch.chdir(tmp_path)
    with pytest.raises(CycleError) as info:
        find_cycle("nowhere")
    message = str(info.value)
    assert "unknown cycle 'nowhere'" in message
    assert str((PROJECT / "cycles").resolve()) in message
    assert "braunschweig" in message and "manhattan" in message
    assert "HEVDP_CYCLE_PATH" in message


def test_missing_path(tmp_path):
    """A path that does not exist is reported as such."""
    with pytest.raises(CycleError, match=r"no such file"):
        find_cycle(str(tmp_path / "gone.csv"))


def test_import_round_trip(tmp_path, monkeypatch):
    """Import writes NAME.csv (km/h, 4 decimals, grade kept) that is then found by name."""
    source = write(tmp_path / "src.csv", "time_s,speed_mph,grade_percent\n"
                                         "0,0,0\n0.5,10,1.25\n2,20,-3\n3,0,0\n")
    dest = tmp_path / "imported"
    target = import_cycle(source, "my_route-2", dest_dir=dest)
    assert target == dest / "my_route-2.csv"
    assert target.read_text() == ("time_s,speed_kmh,grade_percent\n0,0.0000,0.0000\n"
                                  "0.5,16.0934,1.2500\n2,32.1869,-3.0000\n3,0.0000,0.0000\n")
    assert os.listdir(dest) == ["my_route-2.csv"]  # no temporary file left behind
    monkeypatch.setenv("HEVDP_CYCLE_PATH", str(dest))
    assert find_cycle("my_route-2") == target.resolve()
    assert "my_route-2" in dict(list_cycles())
    original, imported = read_cycle_file(source), load_cycle("my_route-2", dt_s=0.5)
    assert imported.speed_mps[[0, 1, 4, 6]] == pytest.approx(original.speed_mps, abs=5e-5 / 3.6)


def test_import_refuses_overwrite(tmp_path):
    """An existing cycle is only replaced with overwrite=True."""
    source = write(tmp_path / "src.csv", "time_s,speed_kmh\n0,0\n1,1\n")
    target = import_cycle(source, "route", dest_dir=tmp_path)
    with pytest.raises(CycleError, match=r"route\.csv: cycle 'route' already exists"):
        import_cycle(source, "route", dest_dir=tmp_path)
    write(source, "time_s,speed_kmh\n0,0\n1,2\n")
    import_cycle(source, "route", dest_dir=tmp_path, overwrite=True)
    assert target.read_text().endswith("1,2.0000\n")


def test_import_default_user_dir(tmp_path):
    """Without dest_dir the cycle goes to the user folder, which is then searched."""
    source = write(tmp_path / "src.csv", "time_s,speed_kmh\n0,0\n1,1\n")
    target = import_cycle(source, "mine")
    assert target == user_cycle_dir() / "mine.csv"
    assert find_cycle("mine") == target.resolve()


@pytest.mark.parametrize("name", ["", "a b", "../x", "x.csv", "ü"])
def test_import_rejects_bad_names(tmp_path, name):
    """Names are limited to letters, digits, '_' and '-'."""
    source = write(tmp_path / "src.csv", "time_s,speed_kmh\n0,0\n1,1\n")
    with pytest.raises(CycleError, match=r"invalid cycle name"):
        import_cycle(source, name, dest_dir=tmp_path)


def test_import_validates_source(tmp_path):
    """A malformed source is rejected before anything is written."""
    source = write(tmp_path / "src.csv", "time_s,speed_kmh\n0,0\n1,-1\n")
    with pytest.raises(CycleError, match=r"speed is negative"):
        import_cycle(source, "bad", dest_dir=tmp_path / "out")
    assert not (tmp_path / "out").exists()
