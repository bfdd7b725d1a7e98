"""docs/swap-a-block.md: its interface tables are the modelDescriptions' (generated, never drifting), and
its template controller (fmus/pd_controller_fmu.py), built by build_fmus.py, runs in Fotouhi case 1
and agrees with the monolithic scipy reference to O(h) (issue 28)."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
DOC = ROOT / "docs" / "swap-a-block.md"

pytestmark = pytest.mark.fmu



def test_interface_tables_are_the_built_fmus_modeldescriptions(fmu_dir):
    from docs_tables import BLOCKS, render_doc

    text = DOC.read_text()
    assert render_doc(text, fmu_dir) == text, ("docs/swap-a-block.md is out of step with the FMUs' "
                                               "modelDescriptions: run python3 tools/docs_tables.py --write")
    for model in BLOCKS:
        assert f"<!-- interface {model} -->" in text, model
    # the script's check mode says the same, exit 0
    done = subprocess.run([sys.executable, str(ROOT / "tools" / "docs_tables.py"), "--fmu-dir", str(fmu_dir)],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr


def test_tables_follow_the_modeldescription_not_a_copy(fmu_dir):
    # each row of a block's table is that variable as fmpy reads it from the built FMU
    from fmpy import read_model_description

    from docs_tables import block_table

    md = read_model_description(str(fmu_dir / "TwoLinkArm.fmu"))
    table = block_table(fmu_dir / "TwoLinkArm.fmu")
    rows = [r for r in table.splitlines()[2:]]
    assert len(rows) == len(md.modelVariables)
    tau = next(r for r in rows if r.startswith("| tau[1] |"))
    v = next(v for v in md.modelVariables if v.name == "tau[1]")
    assert f"| {v.causality} |" in tau and f"| {v.unit or v.declaredType.unit} |" in tau
    ddphi = next(r for r in rows if r.startswith("| ddphi[1] |"))
    deps = next(u for u in md.outputs if u.variable.name == "ddphi[1]").dependencies
    assert " ".join(d.name for d in deps) in ddphi


def test_template_declares_units_and_dependencies(fmu_dir):
    from fmpy import read_model_description
    from fmpy.validation import validate_fmu

    fmu = fmu_dir / "PDComputedTorque.fmu"
    assert validate_fmu(str(fmu)) == []
    md = read_model_description(str(fmu))
    for v in md.modelVariables:
        if v.type == "Real":
            assert v.unit or v.declaredType, v.name                        # plain pythonfmu declares none
    inputs = sorted(v.name for v in md.modelVariables if v.causality == "input")
    assert len(inputs) == 10
    deps = {u.variable.name: sorted(d.name for d in u.dependencies) for u in md.outputs}
    assert deps["tau[1]"] == deps["tau[2]"] == inputs                     # every input, declared
    assert deps["e[1]"] == ["phi[1]", "phi_d[1]"]


@pytest.mark.integration
def test_template_runs_in_case1_and_agrees_with_the_reference_to_order_h(fmu_dir):
    """Oracle: the monolithic scipy reference (papers/fotouhi1999/reference.py, DOP853 at rtol 1e-10) of
    case 1 with the adaptive controller's estimation switched off and its known values the true ones:
    the same control law in continuous time. The co-simulation holds the torque over each step
    (zero-order hold), so the angle error to the reference is O(h): halving h about halves it (ratio
    1.6 .. 2.6, as tests/integration/test_fotouhi_cosim.py asks of the adaptive loop)."""
    from armcosim import run_scenario
    from armcosim.papers.fotouhi1999 import reference
    from armcosim.scenario import load_scenario

    stop = 2.0
    errs = []
    for h in (0.002, 0.001, 0.0005):
        sc = load_scenario(ROOT / "scenarios" / "fotouhi_case1_pd.toml", stop=stop, step=h)
        res = run_scenario(sc)
        assert res.status == "ok"
        ref_sc = load_scenario(ROOT / "scenarios" / "fotouhi_case1.toml", stop=stop, step=h,
                               set={"controller.estimate[1]": False, "controller.estimate[2]": False,
                                    "controller.p_hat0[1]": 4.0, "controller.p_hat0[2]": 2.0})
        setup = reference.load_setup(ref_sc)
        ref = reference.columns(reference.simulate(setup), setup)
        assert np.array_equal(ref["time"], res.time)
        err = max(float(np.max(np.abs(res[f"plant.phi[{j}]"] - ref[f"plant.phi[{j}]"]))) for j in (1, 2))
        errs.append(err)
        # analytic: with the true model and e(0) = de(0) = 0, e'' + kv e' + kp e = 0 gives e = 0 for all t;
        # the reference has it to rounding, the co-simulation to the hold's O(h): measured 3.9e-3 rad/s * h
        # (7.7e-6 rad at h = 2 ms), bound 5e-3 rad/s * h (the adaptive case 1 peaks near 1e-2 rad)
        assert max(float(np.max(np.abs(ref[f"controller.e[{j}]"]))) for j in (1, 2)) < 1e-9
        assert float(np.max(np.abs(res["controller.e"]))) < 5e-3 * h
    ratios = [errs[0] / errs[1], errs[1] / errs[2]]
    assert all(1.6 < r < 2.6 for r in ratios), (errs, ratios)
    assert errs[-1] < 1e-5, errs
