"""Figures: the common style, every format of output.figure_formats, real images (no DP run)."""

from __future__ import annotations

from pathlib import Path

import matplotlib.image as mpimg
import numpy as np
import pytest

from hevdp.plots import reference as rplots, style


def _real_png(p: Path) -> bool:
    img = mpimg.imread(p)
    return p.stat().st_size > 10_000 and float(img[..., :3].std()) > 0.02


@pytest.fixture
def formats():
    style.set_formats(["png", "pdf", "svg"])
    yield
    style.set_formats(["png"])


def test_labels_are_human():
    assert style.cycle_name("orange_county") == "Orange County"
    assert style.cycle_name("/tmp/pytest-1/trapez.csv") == "trapez"
    assert style.case_label({"cycle.name": "manhattan", "vehicle.battery.capacity_Ah": 40.0}) == "Manhattan, C_BAT = 40 Ah"
    assert style.slug("/tmp/x y/trapez.csv") == "trapez"
    assert style.cycle_color("braunschweig") != style.cycle_color("manhattan")
    with pytest.raises(ValueError, match="jpg"):
        style.set_formats(["jpg"])


def test_reference_figures_in_every_format(tmp_path, formats):
    t = np.arange(600.0)
    soc = 0.85 + 0.02 * np.sin(t / 50)
    v = 30 * np.clip(np.sin(t / 40), 0, None)
    p = rplots.soc_over_time([rplots.Trace("Braunschweig", style.cycle_color("braunschweig"), t, soc, v)], tmp_path / "soc.png")
    its = [soc + 0.005 * (2 - q) for q in range(3)]
    tubes = [(x - w / 2, x + w / 2) for x, w in zip(its, (1.0, 0.5, 0.25))]
    q = rplots.idp_iterations(t, its, "braunschweig", tmp_path / "idp_iterations_braunschweig.png", tubes, [6.41, 6.40, 6.399])
    rng = np.random.default_rng(1)
    power = np.where(rng.random(t.size) < 0.5, 0.0, rng.uniform(20, 150, t.size))
    eta = np.where(power > 0, 0.30 + 0.04 * rng.random(t.size), 0.0)
    h = rplots.egu_efficiency_histogram({"Braunschweig": (eta, power)}, {"Braunschweig": "#0072B2"}, tmp_path / "h.png")
    for f in (p, q, h):
        assert _real_png(f), f
        assert f.with_suffix(".pdf").stat().st_size > 1000 and f.with_suffix(".svg").stat().st_size > 1000
    # a paper's two-column width, readable fonts
    assert style.size("page")[0] == 7.0 and style.size("column")[0] == 3.5
    assert style.RC["font.size"] >= 7


@pytest.mark.parametrize("exc", [KeyboardInterrupt, OSError])
def test_a_save_cut_short_leaves_no_temporary_file(tmp_path, formats, exc):
    """Ctrl-C or a full disk while a format is written: the error goes on, and neither a
    half-written temporary file nor that format's file stays; the formats done before stay."""
    from hevdp.plots.common import save
    fig, ax = style.subplots()
    ax.plot([0, 1], [0, 1])
    real = fig.savefig

    def cut(fname, *a, format=None, **k):
        if format == "pdf":
            Path(fname).write_bytes(b"%PDF-1.4 half")
            raise exc("cut")
        return real(fname, *a, format=format, **k)

    fig.savefig = cut
    with pytest.raises(exc):
        save(fig, tmp_path / "x.png")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x.png"]


def test_model_figures(tmp_path):
    from hevdp.config.loader import load_vehicle
    from hevdp.plots.models import plot_all
    from hevdp.vehicles import build_bus
    v, base = load_vehicle()
    paths = plot_all(build_bus(v, base), tmp_path)
    assert [p.name for p in paths] == ["motor_efficiency.png", "battery_ocv.png", "pe_efficiency.png", "egu_efficiency.png"]
    for p in paths:
        assert _real_png(p), p


def test_motor_temperatures_one_case_per_cycle(tmp_path):
    """Fig. 6.13 of a gear sweep: one case per cycle (the one-gear case), not all of them."""
    import pandas as pd

    from hevdp.plots import motors

    rows, trajs = [], {}
    t = np.arange(300.0)
    for cyc in ("braunschweig", "manhattan"):
        for g2 in (2.0, 1.0, 1.4):
            for vd in (False, True):
                cid = f"{cyc}-{g2}-{vd}"
                rows.append({"case_id": cid, "cycle": cyc, "gear2_factor": g2, "voltage_dependent": vd})
                p = tmp_path / f"{cid}.parquet"
                pd.DataFrame({"time_s": t, "winding_C": 40 + g2 * np.sin(t / 30) ** 2,
                              "rest_C": 40 + 0.5 * g2 * np.sin(t / 60) ** 2}).to_parquet(p)
                trajs[cid] = p
    drawn = []
    from matplotlib.axes import Axes
    real_plot = Axes.plot

    def spy(ax, x, y, *a, **k):
        drawn.append(k.get("label"))
        return real_plot(ax, x, y, *a, **k)

    Axes.plot = spy
    try:
        png = motors.figure_6_13(pd.DataFrame(rows), trajs, tmp_path / "plots")
    finally:
        Axes.plot = real_plot
    assert drawn == ["Braunschweig: windings ϑ_w", "Braunschweig: other parts ϑ_r",
                     "Manhattan: windings ϑ_w", "Manhattan: other parts ϑ_r"]
    assert _real_png(png)


def test_legend_has_one_entry_per_line_a_reader_can_tell_apart():
    x = np.arange(10.0)
    fig, ax = style.subplots()
    for q, price in enumerate((300, 500, 700)):      # three battery prices that change nothing
        ax.plot(x, 2 * x, label=f"1.4 €/l, {price} €/kWh")
    ax.plot(x, 3 * x, label="1.8 €/l, 300 €/kWh")
    leg = style.legend_right(ax)
    texts = [t.get_text() for t in leg.get_texts()]
    assert texts == ["1.4 €/l, 300 €/kWh; 1.4 €/l, 500 €/kWh; 1.4 €/l, 700 €/kWh", "1.8 €/l, 300 €/kWh"]


def test_figures_per_architecture_and_small_multiples(tmp_path):
    import pandas as pd

    from hevdp.plots import causal, powertrain

    t = np.arange(300.0)
    traj = pd.DataFrame({"time_s": t, "speed_kmh": 30 * np.clip(np.sin(t / 40), 0, None), "gear": 1 + (t // 60) % 3,
                         "engine_on": (t // 30) % 2, "engine_power_kW": 50 * ((t // 30) % 2),
                         "battery_power_kW": 20 * np.sin(t / 20), "fuel_cell_power_kW": 40 + 0 * t})
    for arch in ("parallel", "fuelcell"):
        assert _real_png(powertrain.powertrain_over_time(traj, arch, "manhattan", tmp_path / f"{arch}.png"))
    from matplotlib.axes import Axes
    axes_made = []
    real = Axes.set_title

    def spy(ax, label, *a, **k):
        axes_made.append(label)
        return real(ax, label, *a, **k)

    Axes.set_title = spy
    try:
        strategies = ["thermostat", "ecms_const", "ecms_dp", "aecms:manhattan"]
        frame = pd.DataFrame({"time_s": t, "soc": 0.85 + 0 * t, **{f"soc_{s}": 0.85 + 0.01 * q * np.sin(t / 30)
                                                                   for q, s in enumerate(strategies)}})
        assert _real_png(causal.soc_over_optimum(frame, "Manhattan", tmp_path / "soc.png"))
        powertrain.powertrain_over_time(traj, "parallel", "manhattan", tmp_path / "p.png")
    finally:
        Axes.set_title = real
    assert strategies == axes_made[:4]   # one panel per strategy
    assert axes_made[4].startswith("Parallel hybrid bus, Manhattan")
