"""Promises of the sweep design over families of inputs (hypothesis) and every member of a tie.

Oracles: decimal arithmetic for step grids (the values a user writes are decimal; a grid
``a:b:step=S`` whose ``b`` is ``a + k S`` in decimals has k + 1 points ending at ``b``, however
those decimals round in binary); for a tie, the tie's names themselves: each of them set by
``--set`` as well is a clash, whichever position it has in the tie.
"""
from __future__ import annotations

from decimal import Decimal

import pytest
from hypothesis import given, settings, strategies as st

from armcosim import sweep as sw
from armcosim.sweep.runner import plan

CASE1 = "fotouhi_case1.toml"

decimals = st.integers(min_value=-5000, max_value=5000)
places = st.integers(min_value=0, max_value=3)


@pytest.mark.unit
@settings(max_examples=400, deadline=None)
@given(ia=st.one_of(decimals, st.none()), m=st.integers(min_value=0, max_value=60),
       istep=st.integers(min_value=1, max_value=999), k=st.integers(min_value=0, max_value=60),
       d=places, sign=st.sampled_from([1, -1]))
def test_a_step_grid_ends_at_b_when_b_is_on_the_decimal_grid(ia, m, istep, k, d, sign):
    """``a:b:step=S`` with b = a + k S (decimals of up to 3 places): k + 1 points, the i-th
    equal to the double nearest the decimal a + i S, the last one b itself.

    0:0.3:step=0.1 is the case a floor((b - a)/S) without tolerance gets wrong
    ((0.3 - 0)/0.1 = 2.9999999999999996 in binary); this covers the family, both signs, and
    grids through 0 (``ia`` None: a = −m S, so the m-th point is 0, where rounding to
    significant digits cannot remove an error like 0.3 − 3·0.1 = −5.6e-17)."""
    q = Decimal(1).scaleb(-d)
    s = Decimal(istep) * q * sign
    a = Decimal(ia) * q if ia is not None else -m * s
    b = a + k * s
    text = f"{a}:{b}:step={s}"
    vals = [p["x.y"] for p in sw.design({"x.y": text})]
    assert len(vals) == k + 1, text
    assert vals == [float(a + i * s) for i in range(k + 1)], text
    assert vals[-1] == float(b)


@pytest.mark.unit
@pytest.mark.parametrize("text, n", [("0:0.3:step=0.1", 4), ("0.1:0.7:step=0.1", 7), ("1:2.1:step=0.1", 12),
                                     ("0:1:step=0.1", 11), ("0.3:0:step=-0.1", 4), ("0:0.35:step=0.1", 4)])
def test_step_grids_not_exact_in_binary_keep_their_endpoint(text, n):
    vals = [p["x.y"] for p in sw.design({"x.y": text})]
    assert len(vals) == n
    a, b = (Decimal(t) for t in text.split(":")[:2])
    if (b - a) / Decimal(text.split("=")[1]) % 1 == 0:
        assert vals[-1] == float(b)


TIE = ("controller.kp[1]", "controller.kp[2]", "controller.kv[2]")


@pytest.mark.fmu
@pytest.mark.parametrize("fixed", TIE)
def test_every_variable_of_a_tie_set_also_by_set_is_a_clash(fmu_dir, scenarios_dir, fixed):
    """Each name of a three-variable tie, fixed by ``set=``, is reported (not only the first)."""
    with pytest.raises(sw.SweepSpecError) as ei:
        plan(scenarios_dir / CASE1, {",".join(TIE): "100:200:n=2"}, set={fixed: 150.0}, stop=0.01)
    assert ei.value.problems == [f"{fixed}: both varied and fixed by set; drop one"]


@pytest.mark.fmu
def test_a_tie_with_no_variable_set_plans_every_point(fmu_dir, scenarios_dir):
    points, _ = plan(scenarios_dir / CASE1, {",".join(TIE): "100:200:n=2"}, set={"controller.kv[1]": 25.0},
                        stop=0.01)
    assert points == [{n: v for n in TIE} for v in (100, 200)]


@pytest.mark.unit
@pytest.mark.parametrize("tie", ["c.x,c.x", "c.x,c.y,c.x", "c.y,c.x[1],c.x[1]"])
def test_a_tie_naming_a_variable_twice_is_refused(tie):
    """Wherever the repeated name stands in the tie, the design is refused with one problem
    saying so (a tie sets each of its variables once)."""
    with pytest.raises(sw.SweepSpecError) as ei:
        sw.design({tie: "1:2:n=2"})
    assert ei.value.problems == [f"--vary {tie}: a variable is named twice in the tie"]


@pytest.mark.fmu
@pytest.mark.parametrize("varied, fixed", [("controller.kp[1]", {"controller.kp": [150.0, 150.0]}),
                                           ("controller.kp[1],controller.kp[2]", {"controller.kp": 150.0})])
def test_a_vector_and_element_split_between_vary_and_set_is_a_clash(fmu_dir, scenarios_dir, varied, fixed):
    """The vector rule (a vector and one of its elements set in the same place is an error)
    holds between --vary and --set too: --set controller.kp=[...] with --vary controller.kp[1]
    was accepted, leaving which value wins unsaid."""
    with pytest.raises(sw.SweepSpecError) as ei:
        plan(scenarios_dir / CASE1, {varied: "100:200:n=2"}, set=fixed, stop=0.01)
    assert ei.value.problems == [f"{varied.replace(',', ', ')}: both varied and fixed by set; drop one"]
