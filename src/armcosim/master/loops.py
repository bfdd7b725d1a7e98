"""Algebraic loops solved at a communication point.

A loop of direct feedthrough (``y1 = f1(u1)``, ``u2 = y1``, ``y2 = f2(u2)``, ``u1 = y2``) has no
order in which every input can be set from an output already read. The master tears it at its
outputs ``x``: one *evaluation* sets every input from the stored ``x`` (and the other outputs),
then reads the loop's outputs again, ``G(x)`` (the plan's propagation with the loops' outputs read
last, :func:`~armcosim.master.algorithms.schedule_propagation`). The loop is solved when
``x = G(x)``.

Why no FMU state is needed
--------------------------
Between two ``fmi2DoStep`` calls, a co-simulation FMU's outputs are a function of its inputs and of
its state, and setting inputs does not change that state (FMI 2.0, section 4.2.4: inputs set at a
communication point are used by the next step). So ``G`` can be evaluated as often as wanted at
``t_k``, the last evaluation's inputs are the ones the step takes, and a finite-difference
Jacobian costs one evaluation per loop output, without ``fmi2GetFMUstate``.

The solver
----------
1. Fixed point with Aitken's dynamic relaxation (Irons & Tuck 1969; Küttler & Wall 2008):
   ``x ← x + ω r``, ``r = G(x) - x``, ``ω ← -ω rₖ₋₁·(rₖ - rₖ₋₁) / |rₖ - rₖ₋₁|²``: one evaluation per
   iteration, exact in two for a scalar linear loop, convergent for many loops whose plain fixed
   point diverges.
2. Newton on ``F(x) = G(x) - x`` with a forward-difference Jacobian (step ``√ε·max(1, |x|)``) and
   halving line search, when the relaxed fixed point stops reducing the residual (two iterations
   without a decrease below half the best) or leaves a non-finite value.

Converged: ``|G(x)ᵢ - xᵢ| <= tol · max(1, |xᵢ|)`` for every loop output (``[experiment]``
``loop_tolerance``, default 1e-12); at most ``loop_max_iterations`` iterations (default 100; a
Newton iteration counts once, however many evaluations its Jacobian takes). Otherwise a
:class:`~armcosim.errors.StepError` names the loop's variables, the time and the residual.
"""
from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from ..errors import StepError

__all__ = ["LoopSolver", "LoopStats"]

_EPS = float(np.finfo(float).eps)


class LoopStats:
    """What the loop solver did over a run (``run.json`` ``algebraic_loops``)."""

    def __init__(self, loops: Sequence[Sequence[tuple[str, str]]], tol: float, max_iterations: int):
        self.loops = [[f"{c}.{v}" for c, v in lp] for lp in loops]
        self.tol = tol
        self.max_iterations = max_iterations
        self.points = 0
        self.iterations = 0
        self.evaluations = 0
        self.newton_points = 0
        self.max_iterations_used = 0
        self.residual_max = 0.0
        self.residual_max_time: float | None = None
        self.residual_sum = 0.0

    def add(self, t: float, iterations: int, evaluations: int, residual: float, newton: bool) -> None:
        self.points += 1
        self.iterations += iterations
        self.evaluations += evaluations
        self.newton_points += bool(newton)
        self.max_iterations_used = max(self.max_iterations_used, iterations)
        self.residual_sum += residual
        if self.residual_max_time is None or residual > self.residual_max:
            self.residual_max, self.residual_max_time = residual, t

    def as_dict(self) -> dict:
        return {"loops": self.loops, "tolerance": self.tol, "max_iterations": self.max_iterations,
                "method": "fixed point with Aitken relaxation, then Newton (finite-difference Jacobian)",
                "points": self.points, "iterations": self.iterations, "evaluations": self.evaluations,
                "max_iterations_used": self.max_iterations_used, "newton_points": self.newton_points,
                "residual_max": self.residual_max, "residual_max_time": self.residual_max_time,
                "residual_mean": self.residual_sum / self.points if self.points else None,
                "residual_scale": "|G(x) - x| / max(1, |x|), largest over the loop outputs, after the solve"}


class LoopSolver:
    """Solve ``x = G(x)`` on the store slots ``slots`` of the loops' outputs.

    Parameters
    ----------
    store : ndarray
        The execution's float store; ``evaluate(t)`` reads the inputs' sources from it and writes
        ``G(x)`` into ``store[slots]``.
    slots : sequence of int
        Store slots of the loops' outputs (the tear variables ``x``).
    names : sequence of str
        ``"component.variable"`` per slot, for the error message.
    evaluate : callable
        ``evaluate(t)``: one evaluation of the loops at time ``t`` (FMI set/get calls).
    tol, max_iterations : float, int
        ``[experiment].loop_tolerance`` and ``loop_max_iterations``.
    stats : LoopStats
    """

    def __init__(self, store: np.ndarray, slots: Sequence[int], names: Sequence[str],
                 evaluate: Callable[[float], None], *, tol: float, max_iterations: int, stats: LoopStats):
        self.S = store
        self.idx = np.asarray(slots, dtype=np.intp)
        self.names = list(names)
        self.evaluate = evaluate
        self.tol = tol
        self.max_iterations = max_iterations
        self.stats = stats
        self._n = 0

    # ------------------------------------------------------------------ pieces

    def _g(self, x: np.ndarray, t: float) -> np.ndarray:
        """One evaluation: the store's loop outputs set to ``x``, the loops evaluated, ``G(x)``."""
        self.S[self.idx] = x
        self.evaluate(t)
        self._n += 1
        return self.S[self.idx].copy()

    def _scaled(self, r: np.ndarray, x: np.ndarray) -> float:
        return float(np.max(np.abs(r) / np.maximum(1.0, np.abs(x)))) if len(r) else 0.0

    # ------------------------------------------------------------------ solve

    def solve(self, t: float) -> None:
        """Solve the loops at ``t``; afterwards the store holds ``G(x)`` and the FMUs' inputs come from ``x``.

        Raises
        ------
        StepError
            When no ``x`` within ``tol`` is found in ``max_iterations`` iterations (or the loop
            gives non-finite values), naming the loops' variables.
        """
        self._n = 0
        x = self.S[self.idx].copy()
        g = self._g(x, t)
        r = g - x
        res = self._scaled(r, x)
        it, newton = 0, False
        if np.all(np.isfinite(g)) and res > self.tol:
            x, r, res, it, newton = self._relaxed(x, r, res, t)
        if not np.all(np.isfinite(r)) or res > self.tol:
            self._fail(t, x, r, res, it)
        self.stats.add(t, it, self._n, res, newton)

    def _relaxed(self, x: np.ndarray, r: np.ndarray, res: float, t: float):
        """Aitken-relaxed fixed point, then Newton: ``(x, r, residual, iterations, newton used)``."""
        omega = 1.0
        best = res
        stalled = 0
        it = 0
        while it < self.max_iterations:
            it += 1
            x1 = x + omega * r
            g1 = self._g(x1, t)
            r1 = g1 - x1
            if not np.all(np.isfinite(g1)):
                break
            res1 = self._scaled(r1, x1)
            if res1 <= self.tol:
                return x1, r1, res1, it, False
            dr = r1 - r
            den = float(dr @ dr)
            omega = -omega * float(r @ dr) / den if den > 0.0 else 1.0
            if not np.isfinite(omega) or omega == 0.0:
                omega = 1.0
            x, r = x1, r1
            if res1 < 0.5 * best:
                best, stalled = res1, 0
            else:
                stalled += 1
                if stalled >= 2:
                    break
            res = res1
        # Newton from the last finite point (x, r)
        g = self._g(x, t)
        r = g - x
        res = self._scaled(r, x)
        return self._newton(x, r, res, it, t)

    def _newton(self, x: np.ndarray, r: np.ndarray, res: float, it: int, t: float):
        n = len(x)
        while res > self.tol and it < self.max_iterations and np.all(np.isfinite(r)):
            it += 1
            J = np.empty((n, n))
            for j in range(n):
                d = np.sqrt(_EPS) * max(1.0, abs(x[j]))
                xj = x.copy()
                xj[j] += d
                J[:, j] = ((self._g(xj, t) - xj) - r) / d
            try:
                dx = np.linalg.solve(J, -r)
            except np.linalg.LinAlgError:
                dx = np.linalg.lstsq(J, -r, rcond=None)[0]
            lam = 1.0
            for _ in range(30):
                x1 = x + lam * dx
                g1 = self._g(x1, t)
                r1 = g1 - x1
                res1 = self._scaled(r1, x1)
                if np.all(np.isfinite(r1)) and res1 < res:
                    break
                lam *= 0.5
            else:
                x1 = x
                break
            x, r, res = x1, r1, res1
        # leave the FMUs' inputs at x (the store then holds G(x))
        if not np.array_equal(self.S[self.idx], x + r):
            g = self._g(x, t)
            r = g - x
            res = self._scaled(r, x)
        return x, r, res, it, True

    def _fail(self, t: float, x: np.ndarray, r: np.ndarray, res: float, it: int) -> None:
        worst = int(np.nanargmax(np.where(np.isfinite(r), np.abs(r) / np.maximum(1.0, np.abs(x)), np.inf)))
        shown = ", ".join(f"{n} = {v:.12g}" for n, v in zip(self.names, x + r))
        raise StepError(
            f"algebraic loop over {', '.join(self.names)} not solved at t = {t:.9g} s: after {it} iterations "
            f"({self._n} evaluations; fixed point with Aitken relaxation, then Newton) the residual |G(x) - x| / "
            f"max(1, |x|) is {res:.3g} at {self.names[worst]}, above loop_tolerance = {self.tol:g} "
            f"(loop_max_iterations = {self.max_iterations}); last values: {shown}. The loop may have no solution "
            "(a gain of 1 around it) or need more iterations ([experiment].loop_max_iterations) or a looser "
            "[experiment].loop_tolerance; or break it (an output without feedthrough) or use "
            "algorithm = \"gauss-seidel\".",
            component=self.names[worst].split(".", 1)[0], time=t, status="loop", variable=self.names[worst])
