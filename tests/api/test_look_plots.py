"""Issue 28: exploring signals (``plot --vars 'a,b;c'``, slots, time window, difference to a baseline,
run styles, legends beside the axes), ``inspect --wide``/``--markdown``, ``results.mat`` as structs."""
from __future__ import annotations

import re
import warnings
from pathlib import Path

import numpy as np
import pytest

from armcosim import cli

ROOT = Path(__file__).resolve().parents[2]
CASE1 = ROOT / "scenarios" / "fotouhi_case1.toml"

pytestmark = pytest.mark.integration


@pytest.fixture(scope="module")
def two_runs(fmu_dir, tmp_path_factory):
    """Case 1 to 0.6 s twice: bit-identical runs (a, b) and one with a heavier payload (c)."""
    base = tmp_path_factory.mktemp("look")
    for name, extra in (("a", []), ("b", []), ("c", ["--set", "plant.m_b=2.5"])):
        assert cli.main(["run", str(CASE1), "--stop", "0.6", "--out", str(base / name), "--quiet", "--mat",
                         *extra]) == 0
    return base


def _figures(monkeypatch):
    """Keep every figure plot_variables saves: ``{file name: figure}`` (still written)."""
    from armcosim import outputs
    kept = {}
    save = outputs.save_png

    def keep(fig, path):
        kept[Path(path).name] = fig
        fig.canvas.draw()                         # lay it out as saved (constrained layout)
        return save(fig, path)
    monkeypatch.setattr(outputs, "save_png", keep)
    return kept


def test_groups_slots_window_and_legends_beside_the_data(two_runs, tmp_path, monkeypatch, capsys):
    from armcosim.results import load

    kept = _figures(monkeypatch)
    a, b = str(two_runs / "a"), str(two_runs / "b")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert cli.main(["plot", a, b, "--vars", "plant.tip_y,trajectory.y_d;controller.p_hat;"
                         "controller.p_hat[1:2],plant.phi", "--tmin", "0.1", "--tmax", "0.5",
                         "--out", str(tmp_path / "ov")]) == 0
    out, err = capsys.readouterr()
    assert [Path(p).name for p in out.split()] == ["plant.tip_y+trajectory.y_d.png", "controller.p_hat.png",
                                                    "controller.p_hat[1_2]+plant.phi.png"]
    # two signals of one unit share one axes
    fig = kept["plant.tip_y+trajectory.y_d.png"]
    assert len(fig.axes) == 1
    labels = [ln.get_label() for ln in fig.axes[0].get_lines()]
    assert sum("plant.tip_y" in x for x in labels) == 2 and sum("trajectory.y_d" in x for x in labels) == 2
    # p_hat by its base name: only the slots that are not 0 throughout (case 1 estimates m_a, m_b), a note says so
    r = load(a)
    nonzero = [f"controller.p_hat[{k}]" for k in range(1, 11) if np.any(r.data[f"controller.p_hat[{k}]"])]
    drawn = {re.search(r"controller\.p_hat\[\d+\]", ln.get_label()).group(0)
             for ln in kept["controller.p_hat.png"].axes[0].get_lines()}
    assert drawn == set(nonzero) == {"controller.p_hat[1]", "controller.p_hat[2]"}
    assert "controller.p_hat: element(s) 3, 4, 5, 6, 7, 8, 9, 10 are 0 throughout in every run" in err
    # kg and rad: two axes, one time axis; the slot range draws exactly slots 1 and 2
    fig = kept["controller.p_hat[1_2]+plant.phi.png"]
    assert [ax.get_ylabel() for ax in fig.axes] == ["p_hat [kg]", "phi [rad]"]
    assert fig.axes[-1].get_xlabel() == "time [s]"
    assert sorted({re.search(r"p_hat\[\d+\]", ln.get_label()).group(0) for ln in fig.axes[0].get_lines()}) == \
        ["p_hat[1]", "p_hat[2]"]
    for ln in fig.axes[0].get_lines():      # the window: 0.1 .. 0.5 s, the recorded rows in it
        t = np.asarray(ln.get_xdata())
        keep = (r.time >= 0.1) & (r.time <= 0.5)
        assert np.array_equal(t, r.time[keep])
    # the two identical runs: same data, different dash pattern and width, so both stay visible
    lines = fig.axes[0].get_lines()
    first = [ln for ln in lines if ln.get_label().startswith("a:")]
    second = [ln for ln in lines if ln.get_label().startswith("b:")]
    assert first and len(first) == len(second)
    for l1, l2 in zip(first, second):
        assert np.array_equal(l1.get_ydata(), l2.get_ydata())
        assert (l1.get_linestyle(), l1.get_linewidth()) != (l2.get_linestyle(), l2.get_linewidth())
    # legends never over the data: each legend's box lies right of its axes' box
    for name, f in kept.items():
        for ax in f.axes:
            leg = ax.get_legend()
            assert leg is not None, name
            lb, ab = leg.get_window_extent(), ax.get_window_extent()
            assert lb.x0 >= ab.x1 - 1, (name, lb, ab)
            assert lb.x1 <= f.bbox.x1 + 1, (name, "legend cut off the figure")


def test_diff_against_a_baseline(two_runs, tmp_path, monkeypatch, capsys):
    from armcosim.results import compare, load

    kept = _figures(monkeypatch)
    a, b, c = (str(two_runs / n) for n in "abc")
    assert cli.main(["plot", b, c, "--vars", "controller.p_hat[2]", "--diff", a, "--out", str(tmp_path / "d")]) == 0
    err = capsys.readouterr().err
    fig = kept["controller.p_hat[2].png"]
    assert fig.axes[0].get_ylabel() == "p_hat[2] - baseline [kg]"
    lines = {ln.get_label().split(":")[0]: np.asarray(ln.get_ydata()) for ln in fig.axes[0].get_lines()}
    ra, rc = load(a), load(c)
    assert np.all(lines["b"] == 0.0)                                    # bit-identical to the baseline
    np.testing.assert_array_equal(lines["c"], rc["controller.p_hat[2]"] - ra["controller.p_hat[2]"])
    # the noted largest difference is compare()'s (an independent implementation of the same number)
    want = compare(rc, ra, ["controller.p_hat[2]"])["controller.p_hat[2]"]
    m = re.search(r"c: .*max \|controller\.p_hat\[2\] - baseline\| = (\S+) kg at t = (\S+) s", err)
    assert m and float(m.group(1)) == pytest.approx(want["max_abs"], rel=1e-5) and want["max_abs"] > 0.01
    assert float(m.group(2)) == pytest.approx(want["t"], abs=1e-9)
    # a baseline on another grid is refused with one line
    short = tmp_path / "short"
    assert cli.main(["run", str(CASE1), "--stop", "0.2", "--out", str(short), "--quiet"]) == 0
    capsys.readouterr()
    assert cli.main(["plot", a, "--vars", "plant.phi", "--diff", str(short), "--out", str(tmp_path / "e")]) == 2
    err = capsys.readouterr().err
    assert "have different time grids" in err and "Traceback" not in err


def test_inspect_wide_and_markdown_keep_every_description_whole(fmu_dir, capsys):
    from fmpy import read_model_description

    fmu = fmu_dir / "AdaptiveComputedTorque.fmu"
    md = read_model_description(str(fmu))
    descriptions = {v.name: " ".join((v.description or "").split()) for v in md.modelVariables}
    longest = max(descriptions, key=lambda n: len(descriptions[n]))
    assert len(descriptions[longest]) > 60                     # what the old table cut at 57 + "..."
    assert cli.main(["inspect", str(fmu), "--wide"]) == 0
    lines = capsys.readouterr().out.splitlines()
    header = next(ln for ln in lines if ln.startswith("name "))
    assert re.split(r"\s{2,}", header) == ["name", "vr", "causality", "variability", "initial", "type", "unit",
                                           "start", "min", "max", "depends on", "description"]
    rows = {ln.split()[0]: ln for ln in lines[lines.index(header) + 2:] if ln.strip() and not ln.startswith(" ")
            and ln.split()[0] in descriptions}
    assert set(rows) == set(descriptions)
    for name, text in descriptions.items():
        assert rows[name].rstrip().endswith(text), name          # whole, on its own line
    # the narrow form wraps a long description onto continuation lines, never cuts it
    assert cli.main(["inspect", str(fmu)]) == 0
    out = capsys.readouterr().out
    assert "..." not in out.split("output dependencies")[0].replace(descriptions[longest], "")
    flat = " ".join(out.split())
    assert all(text in flat for text in descriptions.values())
    # markdown: one row per variable, the description cell whole
    assert cli.main(["inspect", str(fmu), "--markdown"]) == 0
    table = capsys.readouterr().out.strip().splitlines()
    assert table[0].startswith("| name | vr |") and len(table) == 2 + len(descriptions)
    assert all(table[2 + i].rstrip(" |").endswith(descriptions[v.name].replace("|", "\\|"))
               for i, v in enumerate(md.modelVariables))


def test_results_mat_is_a_struct_of_signals_without_paths(two_runs):
    from scipy.io import loadmat

    from armcosim.results import load

    r = load(two_runs / "a")
    raw = (two_runs / "a" / "results.mat").read_bytes()
    assert str(two_runs).encode() not in raw and str(ROOT).encode() not in raw     # no path of this machine
    m = loadmat(str(two_runs / "a" / "results.mat"), simplify_cells=True)
    assert m["scenario"] == "fotouhi_case1.toml" and m["status"] == "ok"
    sig = m["signals"]
    assert set(sig) == {c.split(".", 1)[0] for c in r.columns[1:]}
    phi = sig["plant"]["phi"]
    assert phi["unit"] == "rad" and phi["name"] == "plant.phi"
    np.testing.assert_array_equal(phi["time"], r.time)
    np.testing.assert_array_equal(phi["values"], r["plant.phi"])            # n x 2, the doubles of results.csv
    assert list(phi["columns"]) == ["plant.phi[1]", "plant.phi[2]"]
    p = sig["controller"]["p_hat"]
    assert p["values"].shape == (len(r.data), 10)
    assert list(p["unit"]) == [r.units[f"controller.p_hat[{k}]"] for k in range(1, 11)]     # kg ... kg.m2 ...
    # every numeric column is in exactly one signal, with its unit
    found = {}
    for comp in sig.values():
        for s in comp.values():
            cols = [s["columns"]] if isinstance(s["columns"], str) else list(s["columns"])
            vals = np.asarray(s["values"]).reshape(len(r.data), -1)
            units = [s["unit"]] * len(cols) if isinstance(s["unit"], str) else list(s["unit"])
            for j, c in enumerate(cols):
                found[c] = (vals[:, j], units[j])
    assert set(found) == {c for c in r.columns[1:] if r.data.dtype[c].kind == "f"}
    for c, (v, unit) in found.items():
        assert np.array_equal(v, r.data[c]) and unit == r.units[c], c
