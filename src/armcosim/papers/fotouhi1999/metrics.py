"""Summary metrics of a run: settling times, error peaks, final values.

All functions take plain numpy arrays (a :class:`~armcosim.results.SimulationResult`'s
``data`` columns or the reference's series), so the co-simulation and the reference are
measured by the same code.
"""
from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence

from ..._lazy import np  # numpy on first use (the CLI start-up imports this module)


def settling_time(t: np.ndarray, y: np.ndarray, target: float, *, fraction: float,
                  start: float | None = None, stop: float | None = None) -> float:
    """First time after which ``|y − target| ≤ fraction·|target|`` holds until ``stop``.

    Only samples with ``start ≤ t < stop`` are considered (default: all); the time is
    measured from ``start``. Returns ``nan`` if ``y`` is outside the band at the last sample.
    """
    t = np.asarray(t)
    y = np.asarray(y)
    lo = t[0] if start is None else start
    hi = np.inf if stop is None else stop
    sel = (t >= lo - 1e-12) & (t < hi - 1e-12)
    tt, yy = t[sel], y[sel]
    if tt.size == 0:
        return math.nan
    outside = np.abs(yy - target) > fraction * abs(target)
    if outside[-1]:
        return math.nan
    idx = np.nonzero(outside)[0]
    return 0.0 if idx.size == 0 else float(tt[idx[-1] + 1] - lo)


def piecewise_targets(t0: float, value0: float, changes: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """``[(time, value), ...]`` of a piecewise-constant true value, sorted, starting at t0."""
    return sorted([(t0, value0)] + list(changes))


def true_values(initial: Mapping[str, float], events: Iterable[tuple[float, str, float]],
                names: Sequence[str], *, t0: float, split: str = "own") -> dict[str, list[tuple[float, float]]]:
    """The true values of plant parameters across timed events: the one place this is worked out.

    Parameters
    ----------
    initial : mapping
        Each parameter's value at ``t0`` (the plant's start values with the scenario's settings).
    events : iterable of (float, str, float)
        ``(time, parameter, value)``: the plant settings of the timed events, in time order.
    names : sequence of str
        The parameters wanted (``"m_a"``, ``"m_b"`` ...).
    t0 : float
        Start of the run (s).
    split : {"own", "any"}
        Where an interval starts: ``"own"`` where this parameter is set; ``"any"`` at every
        event that sets any of ``names`` (the value carried on where this one is not set), so
        settling is measured after every disturbance.

    Returns
    -------
    dict
        ``{name: [(time, value), ...]}`` as :func:`piecewise_targets` gives it.
    """
    if split not in ("own", "any"):
        raise ValueError(f"true_values: split must be 'own' or 'any', got {split!r}")
    events = [(float(t), name, float(v)) for t, name, v in events if name in names]
    out = {}
    for name in names:
        if split == "own":
            changes = [(t, v) for t, n, v in events if n == name]
        else:
            changes, value, seen = [], float(initial[name]), {}
            for t, n, v in events:
                seen.setdefault(t, {})[n] = v
            for t, sets in seen.items():
                value = sets.get(name, value)
                changes.append((t, value))
        out[name] = piecewise_targets(t0, float(initial[name]), changes)
    return out


def ellipse_distance(y: np.ndarray, z: np.ndarray, *, y0: float, z0: float, a: float, b: float,
                     theta: float, iterations: int = 8) -> np.ndarray:
    """Euclidean distance (m) from points (y, z) to the ellipse curve of Fotouhi eq. (36).

    Geometric distance to the path, not to the desired point at the same time: a tip that
    lags along the path has zero path deviation. Newton's method on the foot-point
    condition, started from the point's elliptic angle (accurate for points near the curve).
    """
    c, s_ = math.cos(theta), math.sin(theta)
    dy, dz = np.asarray(y) - y0, np.asarray(z) - z0
    u, v = c * dy + s_ * dz, -s_ * dy + c * dz
    s = np.arctan2(a * v, b * u)
    for _ in range(iterations):
        cs, sn = np.cos(s), np.sin(s)
        f = (a * cs - u) * (-a * sn) + (b * sn - v) * (b * cs)
        df = (a * a * sn * sn - (a * cs - u) * a * cs) + (b * b * cs * cs - (b * sn - v) * b * sn)
        s = s - f / np.where(np.abs(df) > 1e-15, df, 1e-15)
    return np.hypot(a * np.cos(s) - u, b * np.sin(s) - v)


def fotouhi_summary(data, *, controller: str = "controller", plant: str = "plant",
                    trajectory: str = "trajectory", truth: dict | None = None,
                    after: float = 1.0, ellipse: dict | None = None) -> dict:
    """Figures of merit of a Fotouhi run (structured array with ``instance.variable`` columns).

    ``truth`` maps a slot (``"p_hat[1]"``) to its piecewise-constant true values
    ``[(time, value), ...]``; settling times (5 % and 2 %) are measured in each interval,
    from the start of the interval. ``ellipse`` (y0, z0, a, b, theta) adds the geometric
    deviation of the tip from the path, ``max_path_deviation_m``; ``max_tip_error_m`` is the
    distance to the desired point at the same instant.
    """
    t = data["time"]
    c = lambda v: data[f"{controller}.{v}"]
    out = {"final": {}, "settling_5pct": {}, "settling_2pct": {}}
    for slot, changes in (truth or {}).items():
        y = c(slot)
        out["final"][slot] = float(y[-1])
        s5, s2 = [], []
        for i, (ts, value) in enumerate(changes):
            te = changes[i + 1][0] if i + 1 < len(changes) else None
            s5.append(settling_time(t, y, value, fraction=0.05, start=ts, stop=te))
            s2.append(settling_time(t, y, value, fraction=0.02, start=ts, stop=te))
        out["settling_5pct"][slot] = s5
        out["settling_2pct"][slot] = s2
    late = t >= after - 1e-12
    out[f"max_abs_e_after_{after:g}s"] = [float(np.abs(c(f"e[{j}]")[late]).max()) if late.any() else math.nan
                                          for j in (1, 2)]
    out["max_abs_e"] = [float(np.abs(c(f"e[{j}]")).max()) for j in (1, 2)]
    out["max_abs_de"] = [float(np.abs(c(f"de[{j}]")).max()) for j in (1, 2)]
    out["peak_abs_tau"] = [float(np.abs(c(f"tau[{j}]")).max()) for j in (1, 2)]
    if f"{plant}.tip_y" in data.dtype.names and f"{trajectory}.y_d" in data.dtype.names:
        dev = np.hypot(data[f"{plant}.tip_y"] - data[f"{trajectory}.y_d"],
                       data[f"{plant}.tip_z"] - data[f"{trajectory}.z_d"])
        out["max_tip_error_m"] = float(dev.max())
    if ellipse is not None:
        out["max_path_deviation_m"] = float(ellipse_distance(
            data[f"{plant}.tip_y"], data[f"{plant}.tip_z"], **ellipse).max())
    if f"{controller}.resets" in data.dtype.names:
        out["resets"] = int(c("resets")[-1])
    return out
