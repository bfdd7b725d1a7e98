"""A tour of the armcosim Python API (docs/api.md); the test suite runs it.

    python3 examples/api_tour.py [OUT_DIR]

Loads Fotouhi case 1, changes the true payload m_b in Python (validated like a scenario
file), runs both, reads columns with units, compares them, overlays the estimates on one
figure, reruns the changed run from its run.json and checks the rerun is bit-identical.
Needs the FMUs (``python3 build_fmus.py`` or ``$ARMCOSIM_FMU_PATH``).
"""
from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np

import armcosim
from armcosim import api

ROOT = Path(__file__).resolve().parents[1]


def main(out: Path) -> None:
    sc = api.load_scenario(ROOT / "scenarios" / "fotouhi_case1.toml")
    short = api.with_experiment(sc, stop=1.0)                      # 1 s of the 12.6 s manoeuvre
    heavier = api.with_parameters(short, {"plant.m_b": 2.5})       # checked against the FMU's min/max

    try:                                                           # bad values fail before anything runs
        api.with_parameters(short, {"plant.m_b": -1.0})
    except armcosim.ScenarioError as e:
        print("rejected:", str(e).splitlines()[-1].strip())

    base = api.run_scenario(short, out=out / "base", overwrite=True)
    heavy = api.run_scenario(heavier, out=out / "heavy", overwrite=True)
    print(base)                                                    # a one-line repr
    print(heavy)

    p_hat = heavy["controller.p_hat"]                              # a vector by base name: (n, 10)
    print("p_hat shape:", p_hat.shape, "unit:", heavy.unit("controller.p_hat[2]"))
    for r, true_mb in ((base, 2.0), (heavy, 2.5)):
        print(f"{r.label}: m_b estimate {r.final('controller.p_hat[2]'):.4f} kg (true {true_mb} kg)")

    diff = api.compare(base, heavy, ["controller.p_hat[2]", "plant.phi"])
    for col, d in diff.items():
        print(f"largest difference in {col}: {d['max_abs']:.3g} at t = {d['t']:.3f} s")

    paths = api.overlay([out / "base", out / "heavy"], ["controller.p_hat[2]", "controller.e_x"],
                        out=out / "plots", overwrite=True)
    print("figures:", ", ".join(p.name for p in paths))

    again = api.run_scenario(armcosim.rerun_scenario(out / "heavy" / "run.json"), out=out / "rerun",
                             overwrite=True)
    same = all(d["max_abs"] == 0 for d in api.compare(heavy, again).values())
    print("rerun bit-identical:", same and np.array_equal(heavy.data, again.data))

    try:
        df = heavy.to_pandas(["controller.p_hat[1]", "controller.p_hat[2]"])
        print("pandas:", df.shape, df.attrs["units"]["controller.p_hat[2]"])
    except ImportError as e:
        print("pandas: skipped:", e)


if __name__ == "__main__":
    if len(sys.argv) > 1:
        main(Path(sys.argv[1]))
    else:
        with tempfile.TemporaryDirectory() as d:
            main(Path(d))
