"""Issue 28's quick items: paper figure numbers against the papers' captions, a one-line
``repr(Scenario)``, the analysis reports carrying python-control objects."""
from __future__ import annotations

import re
from pathlib import Path

import control
import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]

pytestmark = pytest.mark.unit

#: The captions of the papers (/work/shared/papers/, quoted word for word, cut after the subject):
#: the oracle of the figure numbers our titles give.
FOTOUHI_CAPTIONS = {
    3: "Convergence of the estimated parameters with γ1 = 400 and γ2 = 180 for case 1",
    4: "Adaptive control torques ... for case 1",
    5: "Convergence of the tracking error of the rotations ... for case 1",
    6: "Convergence of the tracking error of the angular velocities ... for case 1",
    7: "Rotations of the links for the desired and calculated paths ... for case 1",
    8: "Angular velocities of the links for the desired and calculated paths ... for case 1",
    9: "Desired (z_bd) and calculated (z_b) trajectories (yz plane) ... for case 1",
    10: "Convergence of the components of the global error, e_φ and e_x ... for case 1",
    11: "Convergence of the estimated parameters with γ1 = 400 and γ2 = 150 for case 2",
    12: "Convergence of the estimated parameters with γ1(0) = 400 and γ2(0) = 180 for case 3",
    13: "Components of the gain matrix Γ(t) ... for case 3",
    14: "Adaptation of the estimated parameters with change in m_b ... for case 4",
    15: "Adaptation of the estimated parameters with change in m_a ... for case 4",
    16: "Adaptation of the estimated parameters with change in m_b ... for case 5",
}
#: Our figure (file stem) -> a word its paper caption must have.
FOTOUHI_SUBJECT = {"estimates": "estimated parameters", "torques": "torques", "angle_errors": "rotations",
                   "rate_errors": "angular velocities", "angles": "Rotations", "rates": "Angular velocities",
                   "tip_path": "trajectories", "error_norms": "global error", "gamma": "gain matrix"}
GE_CAPTIONS = {
    4: "Position tracking under adaptive control", 5: "Constraint force tracking under adaptive control",
    6: "Torques and forces of the manipulators under adaptive control",
    7: "Object position tracking under neural network control",
    8: "Constraint force tracking under neural network control",
    9: "Torques and forces of the manipulators under neural network control",
    10: "The approximation of M^1", 11: "The approximation of C^1", 12: "The approximation of G^I",
}


@pytest.mark.parametrize("case", ["fotouhi_case1", "fotouhi_case2", "fotouhi_case3", "fotouhi_case4a",
                                  "fotouhi_case4b", "fotouhi_case5"])
def test_fotouhi_figure_numbers_are_the_papers_figures_of_that_case(case):
    from armcosim.papers.fotouhi1999.figures import PAPER_FIGURES

    import tomllib
    meta = tomllib.loads((ROOT / "scenarios" / f"{case}.toml").read_text())["metadata"]
    number = meta["estimates_figure"]
    paper_case = re.match(r"fotouhi_case(\d)", case).group(1)
    numbers = dict(PAPER_FIGURES.get(number, {}))
    numbers.setdefault("estimates", number)
    for figure, n in numbers.items():
        caption = FOTOUHI_CAPTIONS[n]
        assert caption.endswith(f"for case {paper_case}"), (case, figure, n, caption)
        assert FOTOUHI_SUBJECT[figure] in caption, (case, figure, n, caption)


def _table(columns, n=40):
    t = np.linspace(0.0, 1.0, n)
    data = np.zeros(n, dtype=[("time", float)] + [(c, float) for c in columns])
    data["time"] = t
    for i, c in enumerate(columns):
        data[c] = 1.0 + 0.1 * np.sin(3 * t + i)
    return data


GE_MODEL_BASED = ["plant.x", "trajectory.x_d", "trajectory.xco_d", "plant.tip_xo", "plant.lambda",
                  "trajectory.lambda_d", "controller.tau[1]", "controller.tau[2]", "controller.f2",
                  "controller.e[1]", "controller.e[2]", "controller.V"]
GE_RBF = [c for c in GE_MODEL_BASED if c != "controller.V"] + [
    "controller.robust[1]", "controller.robust[2]",
    *(f"controller.{X}_{k}" for X in "MCG" for k in ("hat_norm", "norm", "err_norm"))]


@pytest.mark.parametrize("columns, controller", [(GE_MODEL_BASED, "model-based"), (GE_RBF, "rbf")])
def test_ge_runs_get_the_figures_the_paper_shows_for_their_controller(columns, controller, tmp_path, drawn_figures):
    # an RBF run used to get figs. 4-6 too, titled "Ge 2000 fig. 4 ...": the model-based controller's
    from armcosim.papers import figure_sets
    from armcosim.papers.ge2000 import figures as ge

    data = _table(columns)
    cols = list(data.dtype.names)
    seen = drawn_figures(ge)
    for fs in figure_sets():
        if fs.detect(cols):
            fs.make(data, cols, tmp_path, "run", tmp_path)
    numbers = {}
    for name, drawn in seen.items():
        title = drawn["axes"][0][0]
        m = re.search(r"\(Ge 2000 fig\. (\d+)\)", title)
        if m:
            numbers[int(m.group(1))] = (name, title)
    want = {4, 5, 6} if controller == "model-based" else {7, 8, 9, 10, 11, 12}
    assert set(numbers) == want, numbers
    for n, (name, title) in numbers.items():
        assert re.search(rf"fig0?{n}\D", name), (n, name)               # file named for its number
        caption = GE_CAPTIONS[n]
        if n in (7, 8, 9):
            assert "NN control" in title and "neural network control" in caption
        if n in (4, 5, 6):
            assert "NN" not in title and "under adaptive control" in caption


def test_scenario_repr_is_one_short_line(tmp_path):
    from armcosim.scenario import load_scenario

    for name in ("TwoLinkArm.fmu", "EllipseTrajectory.fmu", "AdaptiveComputedTorque.fmu"):
        (tmp_path / name).write_bytes(b"")          # load_scenario only looks the files up
    text = (ROOT / "scenarios" / "fotouhi_case1.toml").read_text()
    (tmp_path / "case1.toml").write_text(text)
    sc = load_scenario(tmp_path / "case1.toml", stop=2.0, fmu_path=[tmp_path])
    r = repr(sc)
    assert "\n" not in r and len(r) < 400, (len(r), r)
    assert r.startswith("<Scenario case1.toml: ") and r.endswith(">")
    for c in sc.components:
        assert f"{c.name}={Path(c.fmu).name}" in r
    assert f"{len(sc.connections)} connections" in r and "t = 0..2 s" in r and "'stop'" in r
    # the fields are all still there, one by one
    assert sc.text == text and sc.components[0].parameters


def test_design_report_carries_the_error_system_as_a_statespace():
    from armcosim.papers.fotouhi1999.analysis import design_report, spr_report
    from armcosim.papers.fotouhi1999.analysis.linearize import error_dynamics, linearize_along

    kp, kv = 225.0, 30.0
    psi = kv / (1 + kp)                                  # eq. (29), written out here
    rep = design_report(kp, kv)
    assert isinstance(rep.system, control.StateSpace)
    assert np.array_equal(np.asarray(rep.system.A), rep.A)
    # joint 1's channel v1 -> e_f1 is G(s) = (s + psi)/(s^2 + kv s + kp) (eq. 16), the other channel 0:
    # the StateSpace evaluated at s = jw against the formula evaluated by hand, to 1e-12 relative
    for w in (0.1, 3.0, 40.0):
        s = 1j * w
        want = (s + psi) / (s * s + kv * s + kp)
        assert abs(complex(rep.system[0, 0](s)) - want) < 1e-12 * abs(want)
        assert abs(complex(rep.system[0, 1](s))) < 1e-15
    spr = spr_report(kp, kv, kyp=False, ispassive=False)
    G = spr.joints[0].G
    assert isinstance(G, control.TransferFunction) and isinstance(spr.system, control.StateSpace)
    for w in (0.1, 3.0, 40.0):                         # G(jw) against the formula evaluated by hand
        s = 1j * w
        assert abs(complex(G(s)) - (s + psi) / (s * s + kv * s + kp)) < 1e-12 * abs((s + psi) / (s * s + kv * s + kp))
    dyn = error_dynamics(kp, kv)
    np.testing.assert_allclose(np.sort_complex(control.poles(dyn.system)), np.sort_complex(dyn.eigenvalues),
                               rtol=1e-12)
    (pt,) = linearize_along([0.5])
    assert isinstance(pt.linearized, control.StateSpace) and pt.linearized.nstates == 4
    # its A in the loop's own states has the eigenvalues of the error-coordinate A (a similarity transform)
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(np.asarray(pt.linearized.A))),
                               np.sort_complex(pt.eigenvalues), rtol=1e-9, atol=1e-9)
    # the objects stay out of the JSON of the reports
    assert "system" not in rep.to_dict() and "G" not in spr.joints[0].to_dict()
