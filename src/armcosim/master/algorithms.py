"""Co-simulation algorithms: the order of set / get / doStep calls.

An :class:`Algorithm` turns a :class:`~armcosim.master.system.System` into a
:class:`Plan`: two lists of :class:`Op` executed by the
:class:`~armcosim.master.Execution` for each communication step ``k``:

``propagate``
    run at ``t_k`` (after the events of ``t_k``) to make the connected inputs
    consistent with their sources; the row of ``t_k`` is recorded after it.
``advance``
    run to go from ``t_k`` to ``t_{k+1}``.

Only the components that are at a communication point of their own
(``k % step_multiple == 0``) take part; the others hold their outputs.

Call order
----------
**Jacobi** (``"jacobi"``): at ``t_k`` values are propagated along the connections
in the topological order of the feedthrough graph (nodes: inputs and outputs;
edges: connections and the output→input dependencies of ModelStructure).
Outputs with no dependencies are read first, then each component whose
feedthrough outputs have all their inputs available sets those inputs and reads
those outputs, then the remaining inputs are set; adjacent calls of one
component are merged when that keeps the order valid, so a component costs one
``fmi2SetReal`` and one ``fmi2GetReal`` unless a feedthrough chain passes through
it.  Then every component does ``fmi2DoStep(t_k, step)``.  A cycle in the
feedthrough graph is an algebraic loop: its outputs are read last, after every input
is set from the stored values, and the execution iterates the propagation until they
agree (:mod:`armcosim.master.loops`); a loop through a discrete variable is a
validation error.

**Gauss-Seidel** (``"gauss-seidel"``): components in the given ``order`` (default:
topological order of the component connection graph, ties and cycles broken by
file order) each set their inputs from the latest values (sources already stepped
give ``t_{k+1}`` values), do the step, and have their outputs read.

**Sampled Jacobi** (``"jacobi-sampled"``): at ``t_k`` every exchanged output is read
once, as the FMU reports it after its last step (a direct-feedthrough output keeps the
value it had for the inputs of the previous step), then every connected input is set,
then every component steps. This is what Ecos' and libcosim's fixed-step algorithms do;
it needs no feedthrough information and has no algebraic loops, at the price of a
one-step delay along every feedthrough path. Use it to compare with those tools.

**Adaptive** (``"adaptive"``): Jacobi's calls, but each macro step ``h`` (a multiple of
``step`` between ``step_min`` and ``step_max``) is taken once whole and once as two halves
from the same saved FMU states; the difference of the exchanged outputs estimates the
local coupling error, and the step is accepted or rolled back (:mod:`.adaptive`).
"""
from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import ClassVar, Literal

from ..scenario.model import ALGORITHMS

__all__ = ["Adaptive", "Algorithm", "GaussSeidel", "algebraic_loops", "Jacobi", "SampledJacobi", "Op", "Plan", "get_algorithm", "find_cycle", "strongly_connected"]


@dataclass(frozen=True)
class Op:
    """One FMI call (vectorised over ``variables``) on one component."""

    kind: Literal["get", "set", "step"]
    component: str
    variables: tuple[str, ...] = ()


@dataclass(frozen=True)
class Plan:
    """What the execution runs per communication step (see module docstring)."""

    propagate: tuple[Op, ...]
    advance: tuple[Op, ...]
    #: The algebraic loops ``propagate`` evaluates once per run (their outputs are read last, from
    #: inputs set from the previous values): each a tuple of ``(component, output)``, solved by
    #: :mod:`armcosim.master.loops` at every communication point. Empty without loops.
    loops: tuple[tuple[tuple[str, str], ...], ...] = ()


# --------------------------------------------------------------------------- graphs


def strongly_connected(nodes: Sequence, edges: dict) -> list[list]:
    """Tarjan's strongly connected components (iterative), in reverse topological order."""
    index: dict = {}
    low: dict = {}
    on: set = set()
    stack: list = []
    out: list[list] = []
    counter = 0
    for root in nodes:
        if root in index:
            continue
        work = [(root, iter(edges.get(root, ())))]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on.add(root)
        while work:
            v, it = work[-1]
            advanced = False
            for w in it:
                if w not in index:
                    index[w] = low[w] = counter
                    counter += 1
                    stack.append(w)
                    on.add(w)
                    work.append((w, iter(edges.get(w, ()))))
                    advanced = True
                    break
                if w in on:
                    low[v] = min(low[v], index[w])
            if advanced:
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[v])
            if low[v] == index[v]:
                comp = []
                while True:
                    w = stack.pop()
                    on.discard(w)
                    comp.append(w)
                    if w == v:
                        break
                out.append(comp)
    return out


def find_cycle(scc: Sequence, edges: dict) -> list:
    """One cycle inside a strongly connected component, as a node list (first node not repeated)."""
    members = set(scc)
    start = min(scc, key=repr)
    path, pos = [start], {start: 0}
    while True:
        nxt = next(w for w in edges.get(path[-1], ()) if w in members)
        if nxt in pos:
            return path[pos[nxt]:]
        pos[nxt] = len(path)
        path.append(nxt)


def component_order(system, preferred: Sequence[str]) -> list[str]:
    """Topological order of the component graph (source → target), SCCs kept together,
    ties and cycles broken by the order of ``preferred``."""
    names = list(preferred)
    rank = {n: i for i, n in enumerate(names)}
    edges: dict[str, set[str]] = {n: set() for n in names}
    for lk in system.links:
        if lk.source[0] != lk.target[0]:
            edges[lk.source[0]].add(lk.target[0])
    sccs = strongly_connected(names, {k: sorted(v, key=rank.get) for k, v in edges.items()})
    which = {n: i for i, comp in enumerate(sccs) for n in comp}
    indeg = {i: 0 for i in range(len(sccs))}
    cedges: dict[int, set[int]] = {i: set() for i in range(len(sccs))}
    for a, bs in edges.items():
        for b in bs:
            if which[a] != which[b] and which[b] not in cedges[which[a]]:
                cedges[which[a]].add(which[b])
                indeg[which[b]] += 1
    key = {i: min(rank[n] for n in comp) for i, comp in enumerate(sccs)}
    ready = sorted((i for i, d in indeg.items() if d == 0), key=key.get)
    out: list[str] = []
    while ready:
        i = ready.pop(0)
        out += sorted(sccs[i], key=rank.get)
        for j in cedges[i]:
            indeg[j] -= 1
            if indeg[j] == 0:
                ready.append(j)
        ready.sort(key=key.get)
    return out


def feedthrough_graph(system) -> dict:
    """Variable-level graph: ``(c, output) → (c', input)`` per link and
    ``(c, input) → (c, output)`` per declared (or assumed) dependency on a connected input."""
    connected = {lk.target for lk in system.links}
    edges: dict = {}
    for lk in system.links:
        edges.setdefault(lk.source, []).append(lk.target)
    for info in system.components:
        for out, deps in info.dependencies.items():
            for d in deps:
                if (info.name, d) in connected:
                    edges.setdefault((info.name, d), []).append((info.name, out))
    return edges


def algebraic_loops(system) -> list[tuple[tuple[str, str], ...]]:
    """The outputs of each algebraic loop of Reals: per strongly connected component of the
    feedthrough graph with more than one node (an output that feeds, maybe through others, an
    input it depends on) whose variables are all Real, its outputs in the order of the
    components, then of the modelDescription. (A loop through a discrete variable is refused
    under Jacobi and left to the sweep under Gauss-Seidel.)"""
    edges = feedthrough_graph(system)
    nodes = sorted(set(edges) | {w for ws in edges.values() for w in ws})
    rank = {c.name: i for i, c in enumerate(system.components)}
    out = []
    for scc in strongly_connected(nodes, edges):
        if len(scc) < 2 or any(system.component(c).variables[v].type != "Real" for c, v in scc):
            continue
        outs = [(c, v) for c, v in scc if system.component(c).variables[v].causality == "output"]
        pos = {c.name: {o: j for j, o in enumerate(c.outputs)} for c in system.components}
        out.append(tuple(sorted(outs, key=lambda cv: (rank[cv[0]], pos[cv[0]][cv[1]]))))
    return sorted(out, key=lambda lp: (rank[lp[0][0]], lp[0][1]))


def _loop_text(system, cycle: list) -> str:
    while system.component(cycle[0][0]).variables[cycle[0][1]].causality != "output":
        cycle = cycle[1:] + cycle[:1]
    return " → ".join(f"{c}.{v}" for c, v in cycle + cycle[:1])


# --------------------------------------------------------------------------- algorithms


class Algorithm(ABC):
    """Base class: checks a system and plans the calls of one communication step."""

    name: ClassVar[str]

    def __eq__(self, other: object) -> bool:        # stateless: one algorithm per class
        return type(self) is type(other)

    def __hash__(self) -> int:
        return hash(type(self))

    def __repr__(self) -> str:
        return f"{type(self).__name__}()"

    def check(self, system) -> list[str]:
        """Problems that make the system unusable under this algorithm (none by default)."""
        return []

    @abstractmethod
    def component_order(self, system) -> list[str]:
        """The component order used by :meth:`plan` and by the initial exchange."""

    @abstractmethod
    def plan(self, system) -> Plan:
        """The :class:`Plan` of one communication step."""


def _needed_outputs(system) -> dict[str, list[str]]:
    """Per component, the outputs read at each communication point: those that feed a
    connection and those that are recorded (by default every output is recorded). An output
    that is neither costs nothing: with ``[output] variables`` restricted, a component with
    many monitoring outputs is read only for what is used."""
    wanted = {tuple(lk.source) for lk in system.links} | {tuple(cv) for cv in system.columns}
    return {c.name: [o for o in c.outputs if (c.name, o) in wanted] for c in system.components}


class Jacobi(Algorithm):
    """All components step from ``t_k`` with inputs propagated at ``t_k`` (see module docstring)."""

    name = "jacobi"

    def check(self, system) -> list[str]:
        """An algebraic loop is solved at every communication point (:mod:`.loops`) when all its
        variables are Reals; one through an Integer, Enumeration or Boolean cannot be, and is refused."""
        edges = feedthrough_graph(system)
        nodes = sorted(set(edges) | {w for ws in edges.values() for w in ws})
        problems = []
        for scc in strongly_connected(nodes, edges):
            if len(scc) < 2:
                continue
            discrete = sorted(f"{c}.{v}" for c, v in scc if system.component(c).variables[v].type != "Real")
            if not discrete:
                continue
            text = _loop_text(system, find_cycle(scc, edges))
            assumed = sorted({f"{c}.{v}" for c, v in scc
                              if system.component(c).variables[v].causality == "output"
                              and not system.component(c).declared.get(v, True)})
            note = (f"; {', '.join(assumed)} declare{'s' if len(assumed) == 1 else ''} no dependencies in "
                    "ModelStructure, so FMI says it may depend on every input" if assumed else "")
            problems.append(
                f"[[connections]]: algebraic loop under jacobi: {text} (each output depends directly on the input "
                f"before it{note}) passes through {', '.join(discrete)}, which {'is' if len(discrete) == 1 else 'are'}"
                " not Real: the master solves loops of Reals only (Newton needs derivatives); declare the outputs' "
                "dependencies in the modelDescription, break the loop, or use algorithm = \"gauss-seidel\"")
        return problems

    def component_order(self, system) -> list[str]:
        return component_order(system, system.order)

    def plan(self, system) -> Plan:
        order = self.component_order(system)
        loops = tuple(algebraic_loops(system))
        torn = frozenset(cv for lp in loops for cv in lp)
        return Plan(propagate=tuple(schedule_propagation(system, order, torn=torn)),
                    advance=tuple(Op("step", c) for c in order), loops=loops)


class GaussSeidel(Algorithm):
    """Components step one after the other, each using the latest values (see module docstring)."""

    name = "gauss-seidel"

    def component_order(self, system) -> list[str]:
        if system.scenario.experiment.order:
            return list(system.scenario.experiment.order)
        return component_order(system, system.order)

    def plan(self, system) -> Plan:
        outs = _needed_outputs(system)
        ins: dict[str, list[str]] = {c.name: [] for c in system.components}
        for lk in system.links:
            ins[lk.target[0]].append(lk.target[1])
        ops: list[Op] = []
        for c in self.component_order(system):
            if ins[c]:
                ops.append(Op("set", c, tuple(ins[c])))
            ops.append(Op("step", c))
            if outs[c]:
                ops.append(Op("get", c, tuple(outs[c])))
        # loops are broken by the sweep while stepping; the initial exchange solves them (Execution)
        return Plan(propagate=(), advance=tuple(ops), loops=tuple(algebraic_loops(system)))


class SampledJacobi(Algorithm):
    """Read all outputs, set all inputs, step all: no feedthrough resolution (module docstring)."""

    name = "jacobi-sampled"

    def component_order(self, system) -> list[str]:
        return [c.name for c in system.components]

    def plan(self, system) -> Plan:
        outs = _needed_outputs(system)
        ins: dict[str, list[str]] = {c.name: [] for c in system.components}
        for lk in system.links:
            ins[lk.target[0]].append(lk.target[1])
        order = self.component_order(system)
        gets = [Op("get", c, tuple(outs[c])) for c in order if outs[c]]
        sets = [Op("set", c, tuple(ins[c])) for c in order if ins[c]]
        return Plan(propagate=tuple(gets + sets), advance=tuple(Op("step", c) for c in order))


class Adaptive(Jacobi):
    """Jacobi's calls, with the macro step chosen by step doubling and rollback (:mod:`.adaptive`)."""

    name = "adaptive"

    def check(self, system) -> list[str]:
        problems = super().check(system)
        for c in system.components:
            why = []
            if not c.can_get_set_state:
                flag = "canGetAndSetFMUState" if c.fmi_version.startswith("3") else "canGetAndSetFMUstate"
                why.append(f"{c.fmu_path.name} does not offer {flag}, so a rejected step cannot be rolled back")
            if c.step_multiple != 1:
                why.append(f"step_multiple = {c.step_multiple} (adaptive steps are common to all components)")
            for w in why:
                problems.append(f"[components.{c.name}]: algorithm = \"adaptive\" is unavailable: {w}; use "
                                "algorithm = \"jacobi\" (fixed step)")
        if system.inputs:
            problems.append("[experiment].algorithm: \"adaptive\" does not take signal tables (inputs = {...}) yet: "
                            "they are sampled on the fixed grid; use algorithm = \"jacobi\"")
        return problems


_ALGORITHMS = {a.name: a for a in (Jacobi, GaussSeidel, SampledJacobi, Adaptive)}
# The names a scenario may give are the scenario layer's (scenario.model.ALGORITHMS, which cannot
# import the master); the registry must implement exactly those, in that order (checked on import).
if tuple(_ALGORITHMS) != ALGORITHMS:
    raise ImportError(f"armcosim.master.algorithms implements {tuple(_ALGORITHMS)} but "
                      f"armcosim.scenario.model.ALGORITHMS lists {ALGORITHMS}: keep the two the same")


def get_algorithm(name: str) -> Algorithm:
    """The algorithm called ``name`` (``"jacobi"``, ``"gauss-seidel"``, ``"jacobi-sampled"`` or ``"adaptive"``)."""
    try:
        return _ALGORITHMS[name]()
    except KeyError:
        raise ValueError(f"unknown algorithm {name!r}; expected one of {', '.join(_ALGORITHMS)}") from None


# --------------------------------------------------------------------------- Jacobi schedule


def schedule_propagation(system, order: Sequence[str], *, torn: frozenset = frozenset()) -> list[Op]:
    """Set/get calls that propagate values at one communication point.

    Phase A reads outputs without connected-input dependencies; phase B visits
    components whose feedthrough outputs have all their inputs' sources read
    (set those inputs, read those outputs); phase C sets the remaining inputs.
    Then same-component calls are merged where the dependencies allow it.

    ``torn`` (the outputs of algebraic loops) count as read from the start, with the values
    the store holds, and are read last, after every input is set: the calls are then one
    evaluation ``x -> G(x)`` of the loops' outputs, which :mod:`.loops` iterates.
    """
    source = system.source_of()
    outs = _needed_outputs(system)
    ins: dict[str, list[str]] = {c: [] for c in order}
    for lk in system.links:
        ins[lk.target[0]].append(lk.target[1])
    deps: dict[tuple[str, str], set[tuple[str, str]]] = {}
    for c in order:
        info = system.component(c)
        for o in outs[c]:
            deps[(c, o)] = {(c, d) for d in info.dependencies[o] if (c, d) in source}
    read: set = set(torn)
    done_set: set = set()
    ops: list[list] = []  # [kind, comp, [vars]]

    for c in order:  # phase A
        free = [o for o in outs[c] if not deps[(c, o)] and (c, o) not in torn]
        if free:
            ops.append(["get", c, free])
            read.update((c, o) for o in free)
    progress = True
    while progress:  # phase B
        progress = False
        for c in order:
            pending = [o for o in outs[c] if (c, o) not in read]
            if not pending:
                continue
            settable = [i for i in ins[c] if (c, i) not in done_set and source[(c, i)] in read]
            avail = done_set | {(c, i) for i in settable}
            ready = [o for o in pending if deps[(c, o)] <= avail]
            if not ready:
                continue
            needed = set().union(*(deps[(c, o)] for o in ready))
            now = [i for i in settable if (c, i) in needed]
            if now:
                ops.append(["set", c, now])
                done_set.update((c, i) for i in now)
            ops.append(["get", c, ready])
            read.update((c, o) for o in ready)
            progress = True
    for c in order:  # phase C
        rest = [i for i in ins[c] if (c, i) not in done_set]
        if rest:
            ops.append(["set", c, rest])
            done_set.update((c, i) for i in rest)
    for c in order:  # the loops' outputs, G(x)
        last = [o for o in outs[c] if (c, o) in torn]
        if last:
            ops.append(["get", c, last])
    unread = [f"{c}.{o}" for c in order for o in outs[c] if (c, o) not in read]
    if unread:  # only reachable with a feedthrough cycle, which check() rejects
        raise ValueError(f"cannot schedule outputs {', '.join(unread)}: algebraic loop")

    def conflicts(a: list, b: list) -> bool:
        """True if op ``b`` must stay after op ``a``."""
        if a[0] == "get" and b[0] == "set":
            return any(source[(b[1], i)] in {(a[1], o) for o in a[2]} for i in b[2])
        if a[0] == "set" and b[0] == "get" and a[1] == b[1]:
            s = {(a[1], i) for i in a[2]}
            return any(deps[(b[1], o)] & s for o in b[2])
        return False

    merged = True
    while merged:
        merged = False
        for i in range(len(ops)):
            for j in range(i + 1, len(ops)):
                a, b = ops[i], ops[j]
                if a[0] != b[0] or a[1] != b[1]:
                    continue
                between = ops[i + 1:j]
                if not any(conflicts(a, x) for x in between):  # move a down to b
                    b[2] = a[2] + b[2]
                    del ops[i]
                    merged = True
                elif not any(conflicts(x, b) for x in between):  # move b up to a
                    a[2] = a[2] + b[2]
                    del ops[j]
                    merged = True
                if merged:
                    break
            if merged:
                break
    return [Op(k, c, tuple(v)) for k, c, v in ops]


def ops_summary(ops: Iterable[Op]) -> str:
    """``"get traj(6), set ctrl(8), ..."`` for logs and tests."""
    return ", ".join(f"{o.kind} {o.component}" + (f"({len(o.variables)})" if o.kind != "step" else "") for o in ops)
