"""The cross-check runner (issue 27): folders in the FMI Cross-Check layout, judged with fmpy's rule.

The FMUs are the C test FMUs this session compiles (FMI 2.0 CS with inputs, FMI 2.0 and 3.0 model
exchange); the references are closed forms, not runs: ``y = k u`` of the input file's rows for CGain, the
bouncing ball's parabolas between impacts (``ball_oracle``) for Ball and Ball3. The runner must also fail:
a reference that is off by 20 % of its range in the middle, and a reference of a variable the FMU does not have.
"""
from __future__ import annotations

import shutil
import warnings
import zipfile

import numpy as np
import pytest

from armcosim import cli
from armcosim.crosscheck import run_model
from ball_oracle import ball

pytestmark = pytest.mark.integration

OPT = "StartTime, 0.0\nStopTime, {stop}\nStepSize, {step}\nRelTol, 1e-8\n"


def _folder(root, kind, fmu, *, stop, step):
    d = root / "2.0" / kind / fmu.stem
    d.mkdir(parents=True)
    shutil.copy(fmu, d / fmu.name)
    (d / f"{fmu.stem}_ref.opt").write_text(OPT.format(stop=stop, step=step))
    return d


def _gain_folder(root, fmu_dir, *, scale=1.0):
    """CGain (k = 1 by default) driven by a table; the reference is the table itself, the gain's identity."""
    d = _folder(root, "cs", fmu_dir / "CGain.fmu", stop=2.0, step=0.01)
    t = np.linspace(0, 2, 21)
    u = np.sin(3 * t) + t
    (d / "CGain_in.csv").write_text("time,u\n" + "".join(f"{a!r},{b!r}\n" for a, b in zip(t.tolist(), u.tolist())))
    ref = u * np.where(np.abs(t - 1.0) < 0.15, scale, 1.0)
    (d / "CGain_ref.csv").write_text("time,y\n" + "".join(f"{a!r},{b!r}\n" for a, b in zip(t.tolist(), ref.tolist())))
    return d


def _ball_folder(root, fmu, kind="me"):
    d = _folder(root, kind, fmu, stop=3.0, step=0.01)
    _, state_at = ball(3.0)
    t = np.linspace(0, 3, 601)
    hv = np.array([state_at(x) for x in t])
    (d / f"{fmu.stem}_ref.csv").write_text("time,h,v\n" + "".join(
        f"{a!r},{h!r},{v!r}\n" for a, (h, v) in zip(t.tolist(), hv.tolist())))
    return d


def _alltypes3_folder(root, kinds_dir):
    """FMI 3.0 CS with an input file: y[i] = k u[i] (k = 2), x' = u[1] by explicit Euler (exact for inputs
    held over a step: x(t_k) = h * sum of u[1] at t_0 .. t_(k-1)), b_out = not b_in."""
    d = _folder(root, "cs", kinds_dir / "AllTypes3.fmu", stop=1.0, step=0.01)
    t = np.array([0.0, 0.3, 0.7, 1.0])
    u1, u2, b = np.array([0.0, 3.0, -1.0, 2.0]), np.array([1.0, 1.0, 5.0, 5.0]), np.array([0, 0, 1, 1])
    (d / "AllTypes3_in.csv").write_text('time,"u[1]","u[2]",b_in\n' + "".join(
        f"{a!r},{x!r},{y!r},{int(z)}\n" for a, x, y, z in zip(t.tolist(), u1.tolist(), u2.tolist(), b.tolist())))
    tk = np.arange(101) * 0.01
    u1k = np.interp(tk, t, u1)
    x = np.concatenate([[0.0], np.cumsum(0.01 * u1k[:-1])])
    bk = np.where(tk < 0.7 - 1e-12, 0, 1)
    (d / "AllTypes3_ref.csv").write_text("time,y[1],y[2],x,b_out\n" + "".join(
        f"{a!r},{2 * p!r},{2 * q!r},{r!r},{1 - int(z)}\n"
        for a, p, q, r, z in zip(tk.tolist(), u1k.tolist(), np.interp(tk, t, u2).tolist(), x.tolist(), bk.tolist())))
    return d


def test_the_runner_passes_inputs_and_model_exchange(fmu_dir, kinds_dir, tmp_path, capsys):
    _gain_folder(tmp_path, fmu_dir)
    _ball_folder(tmp_path, kinds_dir / "Ball.fmu")
    _ball_folder(tmp_path / "v3", kinds_dir / "Ball3.fmu")
    _alltypes3_folder(tmp_path / "v3", kinds_dir)
    assert cli.main(["crosscheck", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert out.count("PASS") == 4 and "4 of 4 passed" in out, out
    assert "CGain (co-simulation)" in out and "Ball (model-exchange)" in out and "Ball3 (model-exchange)" in out
    assert "AllTypes3 (co-simulation), 4 signals" in out


def test_the_runner_fails_a_wrong_reference(fmu_dir, tmp_path, capsys):
    d = _gain_folder(tmp_path, fmu_dir, scale=1.2)
    r = run_model(d / "CGain.fmu")
    assert not r.passed and r.worst == "y" and 0 < r.rel_out < 0.5, r
    (d / "CGain_ref.csv").write_text("time,nope\n0,1\n2,1\n")
    r = run_model(d / "CGain.fmu")
    assert not r.passed and "has no variable 'nope'" in r.error, r
    assert cli.main(["crosscheck", str(tmp_path)]) == 1
    assert "0 of 1 passed" in capsys.readouterr().out
    assert cli.main(["crosscheck", str(tmp_path / "2.0" / "me")]) == 2


def test_an_fmu_storing_extra_twice_runs(fmu_dir, tmp_path):
    """As the FMI 3.0 Reference FMUs (Roberts) are built: extra/ twice, the same bytes."""
    d = _gain_folder(tmp_path, fmu_dir)
    fmu = d / "CGain.fmu"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with zipfile.ZipFile(fmu, "a") as z:
            for _ in range(2):
                z.writestr("extra/", b"")
                z.writestr("extra/org.fmi-standard.fmi-ls-ref/CGain_out.csv", b"time,y\n0,0\n")
    assert sum(n == "extra/" for n in zipfile.ZipFile(fmu).namelist()) == 2
    assert run_model(fmu).passed
