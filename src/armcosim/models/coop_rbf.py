"""RBF neural-network adaptive motion/force controller of Ge, Huang & Lee (2000), section 3.2.

Model-free alternative to the model-based controller of :mod:`.coop_control`, for the two-arm
example of section 4 (4.2 gives the numbers).  Every element of the reduced-model matrices
``M^1(q^1)`` (3x2), ``C^1(q^1, q^1')`` (3x2) and ``G^1(q^1)`` (3,) of (20)/(112) is estimated by
its own Gaussian RBF network (70), (72)-(80) -- 6 + 6 + 3 = 15 networks of 120 nodes::

    m_kj(q)  ~ theta_kj . xi(q)          (72), (78)     input q^1 in R^2
    c_kj(z)  ~ alpha_kj . zeta(z)        (73), (79)     input z = (q^1, q^1') in R^4
    g_k(q)   ~ beta_k   . eta(q)         (74), (80)     input q^1, eta = xi (same grid)

    a_i(x) = exp(-|x - mu_i|^2 / sigma^2)                (70)

Control law (81), the robust term softened by a boundary layer (remark 5)::

    tau = M_hat q_r'' + C_hat q_r' + G_hat - J^1T n_c (lambda_d + k_lambda z)
          + L^{+T} [K r + K_s sat(r / Delta)]
    z'  = e_lambda = lambda_d - lambda

with ``e^1 = q_d - q`` (29), ``r = e' + K_e e`` (31), ``q_r' = q_d' + K_e e`` (32),
``q_r'' = q_d'' + K_e e'``, ``L^{+T} = L (L^T L)^-1`` for the ``L^{-T}`` of (81) (as in the
model-based controller: ``L`` is 3x2) and ``sat`` the componentwise clip to [-1, 1].

Weight updates (86)-(88), element by element (the GL-matrix products of section 3.2 are
"local": the kj-th network is driven by its own basis vector, the j-th component of
``q_r''`` or ``q_r'`` and the k-th component of ``L r``)::

    theta_kj' = Gamma xi(q)   q_r''_j (L r)_k            (86)
    alpha_kj' = Q     zeta(z) q_r'_j  (L r)_k            (87)
    beta_k'   = U     eta(q)          (L r)_k            (88)

The paper prints these as rates of the estimates with ``Gamma_k``, ``Q_k``, ``U_k`` positive
definite; section 4.2 uses ``Gamma_kij = 0.1``, ``Q_kij = 0.2``, ``U_kij = 5`` (scalars here).

Centres are the crossing points of an even grid over the planned ranges of section 4.2,
``q^1 in [-1.2, 1.7]`` rad and ``q^1' in [-1, 1]`` rad/s, with 120 nodes per network:
``10 x 12`` over ``(theta1, theta2)`` for M and G, ``5 x 6 x 2 x 2`` over
``(theta1, theta2, theta1', theta2')`` for C (:func:`paper_networks`).

Weights are held in ONE flat vector (:func:`split_weights` gives the views): the 6 M networks
(row-major over k, j), then the 3 G networks (so M and G, which share the basis, are one
``(9, l_q)`` matrix-vector product), then the 6 C networks.  One step of the controller
costs two basis evaluations, two matrix-vector products and two outer products (about 20 us,
see docs/paper-notes.md (Ge 2000, RBF controller)), independent of a loop over the 15 networks.

Pure numpy; relative imports only (bundled into the FMU as ``armcosim_models``).
"""
from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from .coop import CoopGeometry, CoopModelError, ell, reduced_model
from .coop_control import check_gain_entries, tracking_errors

__all__ = ["RBFGrid", "RBFNetworks", "RBFGains", "RBFControl", "PAPER_RBF_GAINS",
           "PAPER_Q_RANGE", "PAPER_QD_RANGE", "PAPER_GRID_Q", "PAPER_GRID_Z", "DEFAULT_SIGMA2",
           "grid_nodes", "paper_networks", "gaussian", "weight_count", "split_weights",
           "initial_weights", "rbf_control", "weight_rates", "true_terms", "matrix_norm",
           "true_norms", "true_lists", "estimate_norms",
           "check_rbf_gains", "tracking_energy"]

Vec = Sequence[float] | np.ndarray

#: Planned range of the joint angles, section 4.2 (rad).
PAPER_Q_RANGE: tuple[float, float] = (-1.2, 1.7)
#: Planned range of the joint rates, section 4.2 (rad/s).
PAPER_QD_RANGE: tuple[float, float] = (-1.0, 1.0)
#: Grid of the 2-D networks (M, G) over (theta1, theta2): 10 x 12 = 120 nodes.
PAPER_GRID_Q: tuple[int, int] = (10, 12)
#: Grid of the 4-D networks (C) over (theta1, theta2, theta1', theta2'): 5 x 6 x 2 x 2 = 120.
PAPER_GRID_Z: tuple[int, int, int, int] = (5, 6, 2, 2)
#: Our reading of the paper's "delta^2 = 40" as the variance sigma^2 of (70) (see
#: docs/paper-notes.md (Ge 2000, RBF controller) for the alternatives and the sweep).
DEFAULT_SIGMA2: float = 40.0


# ---------------------------------------------------------------------------- networks
class RBFGrid:
    """Gaussian basis (70) with centres on the crossing points of an even grid.

    Parameters
    ----------
    nodes : sequence of 1-D arrays
        Node coordinates per input dimension; the centres are their Cartesian product in
        C order (last dimension fastest).
    sigma2 : float
        Variance ``sigma^2`` of (70), in the squared units of the input.
    """

    __slots__ = ("nodes", "sigma2", "centres", "_neg_inv")

    def __init__(self, nodes: Sequence[Sequence[float]], sigma2: float):
        self.nodes = tuple(np.asarray(n, dtype=float) for n in nodes)
        self.sigma2 = float(sigma2)
        mesh = np.meshgrid(*self.nodes, indexing="ij")
        #: ``(l, d)`` array of the centres ``mu_i`` (C order).
        self.centres = np.ascontiguousarray(np.stack([m.ravel() for m in mesh], axis=1))
        self._neg_inv = -1.0 / self.sigma2

    def __repr__(self) -> str:
        return f"RBFGrid(sizes={[len(n) for n in self.nodes]}, sigma2={self.sigma2!r})"

    @property
    def size(self) -> int:
        """Number of nodes ``l`` (the length of the basis vector)."""
        return self.centres.shape[0]

    @property
    def dim(self) -> int:
        """Input dimension ``d``."""
        return self.centres.shape[1]

    def basis(self, x: Vec) -> np.ndarray:
        """Basis vector ``a(x)`` of (70), ``exp(-|x - mu_i|^2 / sigma^2)``, shape ``(l,)``."""
        d = self.centres - np.asarray(x, dtype=float)
        return np.exp(np.einsum("ij,ij->i", d, d) * self._neg_inv)


def gaussian(x: Vec, centres: np.ndarray, sigma2: float) -> np.ndarray:
    """Gaussian functions (70), ``a_i(x) = exp(-(x - mu_i)^T (x - mu_i) / sigma^2)``.

    The same evaluation as :meth:`RBFGrid.basis`, for any set of centres.

    Parameters
    ----------
    x : (d,) input
    centres : (l, d) centres ``mu_i``
    sigma2 : float, variance ``sigma^2`` (squared input units)

    Returns
    -------
    ndarray (l,)
    """
    d = centres - np.asarray(x, dtype=float)[None, :]
    return np.exp(-np.sum(d * d, axis=1) / sigma2)


def grid_nodes(low: float, high: float, n: int) -> np.ndarray:
    """``n`` evenly spaced nodes on ``[low, high]`` (both ends included; one node: the middle)."""
    if n == 1:
        return np.array([0.5 * (low + high)])
    return np.linspace(low, high, n)


class RBFNetworks(NamedTuple):
    """The two grids of section 4.2: ``q`` for M and G (72), (74), ``z`` for C (73)."""

    q: RBFGrid
    z: RBFGrid

    @property
    def sizes(self) -> tuple[int, int]:
        """``(l_q, l_z)``: nodes per M/G network and per C network."""
        return self.q.size, self.z.size


def paper_networks(*, sigma2: float = DEFAULT_SIGMA2, sigma2_z: float | None = None,
                   grid_q: Sequence[int] = PAPER_GRID_Q, grid_z: Sequence[int] = PAPER_GRID_Z,
                   q_range: Sequence[float] = PAPER_Q_RANGE,
                   qd_range: Sequence[float] = PAPER_QD_RANGE) -> RBFNetworks:
    """Grids over the planned ranges of section 4.2.

    Parameters
    ----------
    sigma2 : float
        Variance of (70) for the q-networks (rad^2) -- and for the z-networks unless
        ``sigma2_z`` is given (the paper uses one value for all).
    sigma2_z : float or None
        Variance for the 4-D C networks (mixed rad^2 and (rad/s)^2).
    grid_q : (n1, n2)
        Nodes along ``theta1, theta2`` for M and G.
    grid_z : (n1, n2, n3, n4)
        Nodes along ``theta1, theta2, theta1', theta2'`` for C.
    q_range, qd_range : (low, high)
        Angle range (rad) and rate range (rad/s).

    Raises
    ------
    CoopModelError
        Non-positive variance, counts, or an empty range.
    """
    problems = []
    s2z = sigma2 if sigma2_z is None else sigma2_z
    for name, v in (("sigma2", sigma2), ("sigma2_z", s2z)):
        if not (math.isfinite(v) and v > 0):
            problems.append(f"{name}: expected a variance > 0, got {v!r}")
    if len(grid_q) != 2 or len(grid_z) != 4:
        problems.append(f"grid_q/grid_z: expected 2 and 4 counts, got {list(grid_q)}, {list(grid_z)}")
    elif not all(int(n) == n and n >= 1 for n in (*grid_q, *grid_z)):
        problems.append(f"grid counts must be integers >= 1, got {list(grid_q)}, {list(grid_z)}")
    for name, (lo, hi) in (("q_range", q_range), ("qd_range", qd_range)):
        if not (math.isfinite(lo) and math.isfinite(hi) and hi > lo):
            problems.append(f"{name}: expected low < high, got ({lo!r}, {hi!r})")
    if problems:
        raise CoopModelError("invalid RBF networks: " + "; ".join(problems))
    qn = [grid_nodes(q_range[0], q_range[1], int(n)) for n in grid_q]
    zn = ([grid_nodes(q_range[0], q_range[1], int(n)) for n in grid_z[:2]]
          + [grid_nodes(qd_range[0], qd_range[1], int(n)) for n in grid_z[2:]])
    return RBFNetworks(RBFGrid(tuple(qn), float(sigma2)), RBFGrid(tuple(zn), float(s2z)))


def weight_count(net: RBFNetworks) -> int:
    """Number of weights: ``6 l_q`` (M) + ``3 l_q`` (G) + ``6 l_z`` (C)."""
    lq, lz = net.sizes
    return 9 * lq + 6 * lz


def split_weights(w: np.ndarray, net: RBFNetworks) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Views of the flat weight vector (layout: M, G, C).

    Returns
    -------
    Theta : ndarray (3, 2, l_q)
        ``theta_kj`` of (72), row k = 1..3 of ``M^1``, column j = 1..2.
    A : ndarray (3, 2, l_z)
        ``alpha_kj`` of (73).
    B : ndarray (3, l_q)
        ``beta_k`` of (74).
    """
    lq, lz = net.sizes
    return (w[:6 * lq].reshape(3, 2, lq), w[9 * lq:].reshape(3, 2, lz),
            w[6 * lq:9 * lq].reshape(3, lq))


def initial_weights(net: RBFNetworks, *, value: float = 0.0) -> np.ndarray:
    """Initial weights, all equal to ``value`` (default 0: no prior model)."""
    return np.full(weight_count(net), float(value))


# ------------------------------------------------------------------------------- gains
class RBFGains(NamedTuple):
    """Gains of section 4.2 (diagonals of diagonal matrices).

    Attributes
    ----------
    Ke, K, k_lambda
        As :class:`~armcosim.models.coop_control.CoopGains` (``K_e`` (1/s) of (31)-(32),
        ``K`` (N m s/rad) and ``k_lambda`` (1/s) here of (81)).
    Ks : (float, float)
        Robust gain ``K_s`` (N m), (81); the paper gives no value (our choice: 0.5).
    boundary : float
        Boundary-layer width ``Delta`` (rad/s) replacing ``sgn(r)`` by ``sat(r / Delta)``.
    Gamma, Q, U : float
        Learning rates of (86), (87), (88) (scalars: the paper's ``Gamma_kij``, ...).
    """

    Ke: tuple[float, float] = (20.0, 20.0)
    K: tuple[float, float] = (15.0, 15.0)
    k_lambda: float = 15.0
    Ks: tuple[float, float] = (0.5, 0.5)
    boundary: float = 0.01
    Gamma: float = 0.1
    Q: float = 0.2
    U: float = 5.0


#: Gains of section 4.2 with our K_s.
PAPER_RBF_GAINS = RBFGains()


def check_rbf_gains(gains: RBFGains) -> None:
    """Reject wrongly sized, non-finite or non-positive gains (``K_s`` may be 0): a
    :class:`CoopModelError` lists every bad entry (:func:`check_gain_entries`)."""
    check_gain_entries(gains, (("Ke", 2, False), ("K", 2, False), ("Ks", 2, True)),
                       ("k_lambda", "boundary", "Gamma", "Q", "U"), what="RBF controller gains")


# --------------------------------------------------------------------------- control
class RBFControl(NamedTuple):
    """Everything the RBF controller computes at one instant.

    Attributes
    ----------
    tau : ndarray (3,)
        ``(tau11, tau12, tau2)``: arm torques (N m) and manipulator-2 force (N), (81).
    e, ed : ndarray (2,)
        ``e^1`` (rad) (29) and ``e^1'`` (rad/s).
    r : ndarray (2,)
        ``r^1`` (rad/s), (31).
    qdr, qddr : ndarray (2,)
        ``q_r'`` (rad/s) (32) and ``q_r''`` (rad/s^2).
    L : ndarray (3, 2)
    Lr : ndarray (3,)
        ``L r^1``, the error signal of (86)-(88).
    j : ndarray (3,)
        ``J^1T n_c``.
    lambda_cmd : float
        ``lambda_d + k_lambda z`` (N).
    xi : ndarray (l_q,)
        Basis of the M and G networks at ``q^1`` (``eta = xi``).
    zeta : ndarray (l_z,)
        Basis of the C networks at ``z = (q^1, q^1')``.
    M_hat, C_hat : ndarray (3, 2)
        Network estimates (78), (79).
    G_hat : ndarray (3,)
        Network estimate (80).
    robust : ndarray (2,)
        ``K_s sat(r / Delta)`` (N m).
    """

    tau: np.ndarray
    e: np.ndarray
    ed: np.ndarray
    r: np.ndarray
    qdr: np.ndarray
    qddr: np.ndarray
    L: np.ndarray
    Lr: np.ndarray
    j: np.ndarray
    lambda_cmd: float
    xi: np.ndarray
    zeta: np.ndarray
    M_hat: np.ndarray
    C_hat: np.ndarray
    G_hat: np.ndarray
    robust: np.ndarray


def _sat(x: float) -> float:
    return -1.0 if x < -1.0 else (1.0 if x > 1.0 else x)


_INV_SQRT2 = 1.0 / math.sqrt(2.0)


def rbf_control(q1: Vec, qd1: Vec, q1_d: Vec, qd1_d: Vec, qdd1_d: Vec, weights: np.ndarray,
                z: float, *, lambda_d: float, net: RBFNetworks, gains: RBFGains = PAPER_RBF_GAINS,
                geometry: CoopGeometry = CoopGeometry()) -> RBFControl:
    """Neural-network control law (81) with the boundary layer of remark 5.

    ``tau = M_hat q_r'' + C_hat q_r' + G_hat - J^1T n_c (lambda_d + k_lambda z)
    + L (L^T L)^-1 [K r + K_s sat(r / Delta)]``.

    Parameters
    ----------
    q1, qd1 : measured ``q^1`` (rad), ``q^1'`` (rad/s)
    q1_d, qd1_d, qdd1_d : desired ``q_d^1`` (rad), ``q_d^1'`` (rad/s), ``q_d^1''`` (rad/s^2)
    weights : ndarray (:func:`weight_count`,)
        Flat weight vector (layout of :func:`split_weights`).
    z : float
        Integral of the force error (N s).
    lambda_d : float
        Desired contact force (N).
    net : RBFNetworks
    gains : RBFGains
    geometry : CoopGeometry
        Only the link lengths ``d1, d2`` (known kinematics; ``L`` and ``J^1T n_c``).

    Returns
    -------
    RBFControl
    """
    th1, th2 = float(q1[0]), float(q1[1])
    w1, w2 = float(qd1[0]), float(qd1[1])
    e1, e2, ed1, ed2, v1, v2, a1, a2, r1, r2 = tracking_errors(th1, th2, w1, w2, q1_d, qd1_d, qdd1_d, gains.Ke)
    # kinematics of section 4: third row of L; J^1T n_c = [l1, l2, -1] / sqrt(2)
    l1, l2, *_ = ell(th1, th2, geometry.d1, geometry.d2)
    # networks (78)-(80): M and G share xi (one product), C uses zeta
    lq, lz = net.sizes
    xi = net.q.basis((th1, th2))
    zeta = net.z.basis((th1, th2, w1, w2))
    mg = weights[:9 * lq].reshape(9, lq) @ xi
    cz = weights[9 * lq:].reshape(6, lz) @ zeta
    m11, m12, m21, m22, m31, m32, g1, g2, g3 = mg.tolist()
    c11, c12_, c21, c22, c31, c32 = cz.tolist()
    # L^{+T} [K r + K_s sat(r / Delta)], (L^T L)^-1 = I - l l^T / (1 + |l|^2)
    rob1 = gains.Ks[0] * _sat(r1 / gains.boundary)
    rob2 = gains.Ks[1] * _sat(r2 / gains.boundary)
    y1, y2 = gains.K[0] * r1 + rob1, gains.K[1] * r2 + rob2
    sc = (l1 * y1 + l2 * y2) / (1.0 + l1 * l1 + l2 * l2)
    u1, u2 = y1 - l1 * sc, y2 - l2 * sc
    lam_cmd = lambda_d + gains.k_lambda * z
    f = lam_cmd * _INV_SQRT2
    tau = np.array([
        m11 * a1 + m12 * a2 + c11 * v1 + c12_ * v2 + g1 - l1 * f + u1,
        m21 * a1 + m22 * a2 + c21 * v1 + c22 * v2 + g2 - l2 * f + u2,
        m31 * a1 + m32 * a2 + c31 * v1 + c32 * v2 + g3 + f + l1 * u1 + l2 * u2])
    return RBFControl(
        tau, np.array([e1, e2]), np.array([ed1, ed2]), np.array([r1, r2]), np.array([v1, v2]),
        np.array([a1, a2]), np.array([[1.0, 0.0], [0.0, 1.0], [l1, l2]]),
        np.array([r1, r2, l1 * r1 + l2 * r2]),
        np.array([l1 * _INV_SQRT2, l2 * _INV_SQRT2, -_INV_SQRT2]), lam_cmd, xi, zeta,
        mg[:6].reshape(3, 2), cz.reshape(3, 2), mg[6:], np.array([rob1, rob2]))


def weight_rates(ctl: RBFControl, gains: RBFGains = PAPER_RBF_GAINS) -> np.ndarray:
    """Weight rates of (86)-(88), vectorised, in the flat layout of :func:`split_weights`.

    ``theta_kj' = Gamma xi q_r''_j (L r)_k``, ``beta_k' = U xi (L r)_k``,
    ``alpha_kj' = Q zeta q_r'_j (L r)_k``: two outer products, no loop over the networks.

    Returns
    -------
    ndarray (:func:`weight_count`,)
        Units of the weights per second.
    """
    Lr, a, v = ctl.Lr.tolist(), ctl.qddr.tolist(), ctl.qdr.tolist()
    G, Q, U = gains.Gamma, gains.Q, gains.U
    sq = [G * Lr[0] * a[0], G * Lr[0] * a[1], G * Lr[1] * a[0], G * Lr[1] * a[1],
          G * Lr[2] * a[0], G * Lr[2] * a[1], U * Lr[0], U * Lr[1], U * Lr[2]]
    sz = [Q * Lr[0] * v[0], Q * Lr[0] * v[1], Q * Lr[1] * v[0], Q * Lr[1] * v[1],
          Q * Lr[2] * v[0], Q * Lr[2] * v[1]]
    return np.concatenate((np.multiply.outer(sq, ctl.xi).ravel(),
                           np.multiply.outer(sz, ctl.zeta).ravel()))


# ------------------------------------------------------------------------ monitoring
def true_terms(q1: Vec, qd1: Vec, P: Vec, geometry: CoopGeometry = CoopGeometry()
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The true ``M^1`` (3x2), ``C^1`` (3x2), ``G^1`` (3,) of (20) (via :func:`.coop.reduced_model`)."""
    rm = reduced_model(q1, qd1, P, geometry)
    return rm.M1, rm.C1, rm.G1


def matrix_norm(a: np.ndarray) -> float:
    """Frobenius norm ``sqrt(sum a_ij^2)`` (the norm of figures 10-12 is not stated)."""
    return float(math.sqrt(float(np.sum(a * a))))


def true_lists(q1: Vec, qd1: Vec, P: Vec, geometry: CoopGeometry = CoopGeometry()
               ) -> tuple[list[float], list[float], list[float]]:
    """Entries of the true ``M^1``, ``C^1`` (row-major, 6 each) and ``G^1`` (3), scalar arithmetic.

    ``M^1 = [[p1 + 2 p2 c2, p3 + p2 c2], [p3 + p2 c2, p3], M2 L3]``,
    ``C^1 = [C1; M2 L3']`` and ``G^1 = [G1; 0]`` for the example of section 4 (the plant's
    model, ``C^1 = M L' + C L``); equal to :func:`true_terms` at a fraction of the cost (the
    FMU reports them every step, figures 10-12).
    """
    th1, th2 = float(q1[0]), float(q1[1])
    w1, w2 = float(qd1[0]), float(qd1[1])
    p1, p2, p3, p4, p5, p6 = (float(P[i]) for i in range(6))
    d1, d2 = geometry.d1, geometry.d2
    m2o = p6 / d1
    s1, c1 = math.sin(th1), math.cos(th1)
    s2, c2 = math.sin(th2), math.cos(th2)
    s12, c12 = math.sin(th1 + th2), math.cos(th1 + th2)
    l2 = -d2 * (s12 + c12)
    l1 = -d1 * (s1 + c1) + l2
    m12 = p3 + p2 * c2
    h, w12 = p2 * s2, w1 + w2
    k2 = d2 * (s12 - c12) * w12
    k1 = d1 * (s1 - c1) * w1 + k2
    g12 = p5 * c12
    return ([p1 + 2.0 * p2 * c2, m12, m12, p3, m2o * l1, m2o * l2],
            [-h * w2, -h * w12, h * w1, 0.0, m2o * k1, m2o * k2],
            [p4 * c1 + g12, g12, 0.0])


def _norm(v) -> float:
    return math.sqrt(sum(x * x for x in v))


def true_norms(q1: Vec, qd1: Vec, P: Vec, geometry: CoopGeometry = CoopGeometry()
               ) -> tuple[float, float, float]:
    """Frobenius norms ``||M^1||`` (kg m^2), ``||C^1||`` (kg m^2/s), ``||G^1||`` (N m) of (20)."""
    M, C, G = true_lists(q1, qd1, P, geometry)
    return _norm(M), _norm(C), _norm(G)


def estimate_norms(ctl: RBFControl, q1: Vec, qd1: Vec, P: Vec,
                   geometry: CoopGeometry = CoopGeometry()) -> tuple[float, ...]:
    """Norms of figures 10-12 and of the estimation errors, Frobenius.

    Returns
    -------
    tuple of 9 floats
        ``||M_hat||, ||C_hat||, ||G_hat||, ||M^1||, ||C^1||, ||G^1||,
        ||M_hat - M^1||, ||C_hat - C^1||, ||G_hat - G^1||`` (units as :func:`true_norms`).
    """
    M, C, G = true_lists(q1, qd1, P, geometry)
    Mh, Ch, Gh = ctl.M_hat.ravel().tolist(), ctl.C_hat.ravel().tolist(), ctl.G_hat.tolist()
    return (_norm(Mh), _norm(Ch), _norm(Gh), _norm(M), _norm(C), _norm(G),
            _norm([a - b for a, b in zip(Mh, M)]), _norm([a - b for a, b in zip(Ch, C)]),
            _norm([a - b for a, b in zip(Gh, G)]))


def tracking_energy(q1: Vec, r: Vec, P: Vec, geometry: CoopGeometry = CoopGeometry()) -> float:
    """``1/2 r^T M_L(q^1) r`` (J), the first term of the Lyapunov function (89).

    ``M_L = L^T M L`` with the true ``P`` (property 2).  The weight-error terms of (89)
    need the unknown optimal weights and are left out.
    """
    th1, th2 = float(q1[0]), float(q1[1])
    p1, p2, p3 = float(P[0]), float(P[1]), float(P[2])
    m2o = float(P[5]) / geometry.d1
    d1, d2 = geometry.d1, geometry.d2
    c2 = math.cos(th2)
    s12, c12 = math.sin(th1 + th2), math.cos(th1 + th2)
    l2 = -d2 * (s12 + c12)
    l1 = -d1 * (math.sin(th1) + math.cos(th1)) + l2
    a11 = p1 + 2.0 * p2 * c2 + m2o * l1 * l1
    a12 = p3 + p2 * c2 + m2o * l1 * l2
    a22 = p3 + m2o * l2 * l2
    r1, r2 = float(r[0]), float(r[1])
    return 0.5 * (a11 * r1 * r1 + 2.0 * a12 * r1 * r2 + a22 * r2 * r2)
