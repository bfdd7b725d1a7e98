"""``armcosim analyze`` through its own entry point and through the top-level CLI."""
import json

import pytest

from armcosim.papers.fotouhi1999.analysis import cli

pytestmark = pytest.mark.unit


def test_gains_json_case1(capsys):
    rc = cli.main(["gains", "--kp", "225", "--kv", "30", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert rc == 0
    assert out["design"]["psi"] == [30.0 / 226.0] * 2           # eq. (29), exact division
    assert out["design"]["R_diagonal"] and out["design"]["valid"]
    assert out["spr"]["verdict"] == "SPR" and out["spr"]["checks_agree"]
    j = out["spr"]["joints"][0]
    assert j["omega_at_min"] == "inf" and j["hf_limit"] == 30.0 - 30.0 / 226.0


def test_failing_gain_set_report_and_exit_code(capsys):
    rc = cli.main(["gains", "--kp", "225", "--kv", "30,25", "--psi", "0,40"])
    out = capsys.readouterr()
    assert rc == 1
    assert "joint 2: eq. (27) needs kv > psi" in out.out
    assert "w > 24.4949 rad/s" in out.out          # sqrt(40*225/15)
    assert "Traceback" not in out.out + out.err


@pytest.mark.parametrize("argv, message", [
    (["gains", "--kp", "22x", "--kv", "30"], "expected numbers like 225 or 225,200"),
    (["gains", "--kp", "1,2,3", "--kv", "30"], "one value or two comma-separated values"),
    (["sweep", "--kp-range", "1:2", "--kv-range", "1:2:n=3", "--out", "x.png"], "expected a grid a:b:n=N"),
    # the old count form a:b:N is never read as a step: an error naming both forms
    (["sweep", "--kp-range", "25:900:36", "--kv-range", "1:2:n=3", "--out", "x.png"],
     "write 25:900:n=36 for 36 points from 25 to 900, or 25:900:step=36"),
    (["sweep", "--kp-range", "900:25:n=3", "--kv-range", "1:2:n=3", "--out", "x.png"], "increasing grid"),
])
def test_usage_errors_exit_2_without_traceback(argv, message, capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main(argv)
    err = capsys.readouterr().err
    assert exc.value.code == 2 and message in err and "Traceback" not in err


def test_eq29_undefined_is_reported(capsys):
    rc = cli.main(["gains", "--kp", "-1", "--kv", "30", "--no-solvers"])
    assert rc == 2 and "kp[1] = -1" in capsys.readouterr().err


def test_sweep_writes_map(tmp_path, capsys):
    png = tmp_path / "map.png"
    rc = cli.main(["sweep", "--kp-range", "25:400:n=6", "--kv-range", "2:40:step=9.5", "--psi-rule", "fixed:10",
                   "--out", str(png), "--json"])
    out = json.loads(capsys.readouterr().out)
    assert rc == 0 and png.stat().st_size > 1000
    # kv grid 2, 11.5, 21, 30.5, 40: only kv = 2 is not above psi = 10 -> 6 failing points of 30
    assert out["n_points"] == 30 and out["n_spr"] == 24
    rc = cli.main(["sweep", "--kp-range", "25:400:n=3", "--kv-range", "2:40:n=3", "--psi-rule", "bogus", "--out", str(png)])
    assert rc == 2 and "psi-rule: expected 'eq29' or 'fixed:VALUE'" in capsys.readouterr().err


def test_plots_and_top_level_dispatch(tmp_path, capsys):
    armcosim_cli = pytest.importorskip("armcosim.cli")
    rc = armcosim_cli.main(["analyze", "gains", "--kp", "225", "--kv", "30", "--no-solvers",
                            "--plots", str(tmp_path)])
    assert rc == 0
    assert (tmp_path / "bode.png").stat().st_size > 1000 and (tmp_path / "nyquist.png").stat().st_size > 1000
    assert "valid design" in capsys.readouterr().out
