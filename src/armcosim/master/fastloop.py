"""The compiled stepping loop for systems of FMI 2.0 co-simulation FMUs (native or pythonfmu).

On native FMUs the master's Python loop costs an order of magnitude more than the FMUs' own
work (ctypes dispatch and bookkeeping, about 2 µs per FMI call).  :class:`FastLoop` hands
the plan the master compiled (:class:`~armcosim.master.fmi.binding.CompiledOp`: the same
``fmi2GetReal`` / ``fmi2SetReal`` / ``fmi2DoStep`` calls on the same instances, value
references and store slots, in the same order) to a small C loop (``fastloop.c``, shipped
with the package) for each stretch of communication steps with no event.

What the loop gets from the :class:`~armcosim.master.Execution` is declared in one place,
:class:`LoopHost`: the run's components, store and record ops, and the callbacks it reports
through.  It reads no private attribute of the Execution (tests/architecture checks it).  The results are bit-identical to the
Python loop's: the same calls, the same copies, the same time arithmetic.

Python still does everything around it: initialisation, events (the C loop stops before
each event's point and the Python loop makes that step), observers, the progress bar, the
stop flag and streaming (every chunk of ``Execution.CHUNK`` points), and the error messages: each non-OK FMI status is
handed back with the call and the step and goes through ``LoopHost.fail`` (a warning is
logged there and the C loop resumes at the next call), a non-finite value through
``LoopHost.nonfinite`` -- the same :class:`~armcosim.errors.StepError` as the Python loop.

When it is used
---------------
The compiled loop makes the compiled plan's FMI calls on numbers and nothing else: the
``fmi2DoStep`` of each component, ``fmi2GetReal`` into the store, ``fmi2GetInteger`` /
``fmi2GetBoolean`` converted into it, ``fmi2SetReal`` from it, the record-only gets, the
non-finite checks and the rows.  A run takes it only when that is *all* its Python loop would
do between events:

- every component an FMI 2.0 co-simulation FMU: no FMI 3.0, no model exchange. A pythonfmu
  FMU is one (issue 29): its calls enter Python from C, taking the GIL the loop released, as
  they do from the Python loop's ctypes calls; its Python exceptions reach the messages the
  same way (the master's wrapper records them, ``LoopHost.fail`` reads them). That saves the
  Python loop's dispatch of its ten FMI calls per step on Fotouhi case 1 (docs/performance.md,
  "Issue 29");
- one rate (no ``step_multiple``);
- every op of the plan one the C loop makes (:class:`_NotHandled` otherwise: an Integer,
  Enumeration or Boolean input set along a connection, for one);
- no work of the Python loop outside the plan (``LoopHost.python_work``, from
  ``Execution._point_work``: String connections, recorded String variables);
- no observer notified more often than every ``Execution.CHUNK`` points (the progress bar is
  notified every 256);
- the environment variable ``ARMCOSIM_FASTLOOP`` not ``0``, and a C compiler (``$CC``, ``cc`` or
  ``gcc``) that builds ``fastloop.c``.

Otherwise the Python loop runs: one debug line on the ``armcosim.master`` logger and
``run.json``'s ``stepping_loop_reason`` say why.  Events, a request to stop (fmi2Terminated),
FMU errors and warnings are the Python loop's in every run (the C loop stops before them or
hands them back).

The library is built once per source version into ``$XDG_CACHE_HOME/armcosim/fastloop``
(default ``~/.cache/armcosim/fastloop``; ``ARMCOSIM_FASTLOOP_CACHE`` overrides), named by
the source's SHA-256 and written atomically, so concurrent first uses are safe. The folder
must be private (0700, this user's), and a cached library is loaded only if the record
beside it (``.json``: source key, compiler, the library's SHA-256) matches (issue 26).
"""
from __future__ import annotations

import ctypes
import functools
import hashlib
import logging
import os
import platform
import shutil
import subprocess
import tempfile
from collections.abc import Callable, Sequence
from ctypes import POINTER, Structure, c_double, c_int, c_long, c_size_t, c_uint, c_void_p
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .fmi.binding import CompiledOp, RecordOp

__all__ = ["FastLoop", "LoopHost", "library", "why_not", "SOURCE", "ENV"]

log = logging.getLogger("armcosim.master")

SOURCE = Path(__file__).with_name("fastloop.c")
ENV = "ARMCOSIM_FASTLOOP"
_CFLAGS = ("-std=c99", "-O2", "-fPIC", "-shared", "-ffp-contract=off", "-D_POSIX_C_SOURCE=199309L")

OP_GET, OP_SET, OP_STEP, OP_GET_INT = 0, 1, 2, 3
PH_ADVANCE, PH_PROPAGATE, PH_RECORD = 0, 1, 2


class FastOp(Structure):
    _fields_ = [("kind", c_int), ("comp_index", c_int), ("fn", c_void_p), ("comp", c_void_p),
                ("vr", POINTER(c_uint)), ("n", c_size_t), ("values", POINTER(c_double)),
                ("index", POINTER(c_long)), ("target", POINTER(c_double)), ("h", c_double),
                ("ivalues", POINTER(c_int))]


class FastRun(Structure):
    _fields_ = [("adv", POINTER(FastOp)), ("nadv", c_int), ("prop", POINTER(FastOp)), ("nprop", c_int),
                ("rec_ops", POINTER(FastOp)), ("nrec_ops", c_int),
                ("t_start", c_double), ("h", c_double), ("n_total", c_long), ("every", c_long),
                ("S", POINTER(c_double)), ("nS", c_long), ("E", POINTER(c_double)), ("nE", c_long),
                ("rec", POINTER(c_double)), ("rec_rows", c_long), ("timing", c_int),
                ("nrec", c_long), ("spent", POINTER(c_double)),
                ("status", c_int), ("phase", c_int), ("op", c_int), ("k", c_long), ("stop", POINTER(c_int))]


@dataclass(frozen=True, eq=False)
class LoopHost:
    """What an :class:`~armcosim.master.Execution` hands the compiled loop for one run.

    Attributes
    ----------
    components : sequence
        The run's components, by index.  The loop reads their ``name``, ``info`` (the
        :class:`~armcosim.master.system.ComponentInfo`), ``fn`` (FMI function name -> the
        FMU's ctypes function), ``cc`` (the instance, ``c_void_p``), ``h`` (its
        communication step, ``c_double``), ``mult`` (step multiple), ``python`` (a
        pythonfmu instance), ``unzip`` (extraction folder) and ``adapter`` (None for a
        native FMI 2.0 co-simulation FMU).
    store : numpy.ndarray
        The float64 store of exchanged values (``S``) the compiled ops read and write.
    extra : numpy.ndarray
        The recorded values that are not exchanged (``E``), written by ``record_ops``.
    record_ops : sequence of RecordOp
        The gets made when a row is recorded.
    python_work : sequence of str
        What the Python loop does at a communication point besides the compiled plan's calls
        (``Execution._point_work``: "copies the String connections (a.s -> b.s)", ...); the
        compiled loop makes only the plan's calls, so a run with any of it is refused.
    observers : sequence of Observer
        The observers notified during the run (their ``interval`` decides whether the
        compiled loop can run).
    chunk : int
        The loop hands back at least every ``chunk`` points (``Execution.CHUNK``).
    experiment : Experiment
        ``start``, ``step`` and ``n_steps`` of the run.
    spent : list of float
        Seconds spent in each component's calls; the loop adds its own to it.
    fail : callable
        ``fail(status, component_index, call, variables, time)``: a non-OK FMI status; logs
        a warning and returns, or raises StepError.
    nonfinite : callable
        ``nonfinite(k, time, *, extra)``: raises StepError for the first non-finite
        exchanged (``extra=False``) or recorded-only (``extra=True``) value at point ``k``.
    rows : callable
        ``rows() -> int``: the rows recorded so far (the loop records from there).
    set_rows : callable
        ``set_rows(n)``: the rows recorded, after each C call (before any callback above).
    stop_flag : ctypes.c_int or None
        The C mirror of the run's stop flag (:class:`armcosim.signals.StopFlag`): the loop
        returns at the point it reached once it is set (None: at the end of the stretch).
    """

    components: Sequence[Any]
    store: np.ndarray
    extra: np.ndarray
    record_ops: Sequence[RecordOp]
    python_work: Sequence[str]
    observers: Sequence[Any]
    chunk: int
    experiment: Any
    spent: list[float]
    fail: Callable[[int, int, str, Sequence[str], float], None]
    nonfinite: Callable[..., None]
    rows: Callable[[], int]
    set_rows: Callable[[int], None]
    stop_flag: Any = None


def _cache_dir() -> Path:
    if os.environ.get("ARMCOSIM_FASTLOOP_CACHE"):
        return Path(os.environ["ARMCOSIM_FASTLOOP_CACHE"])
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "armcosim" / "fastloop"


def _compiler() -> str | None:
    for cc in (os.environ.get("CC"), "cc", "gcc"):
        if cc and shutil.which(cc):
            return cc
    return None


def _compiler_id(cc: str) -> str:
    """Which compiler ``cc`` is: its resolved path and the first line of ``--version``."""
    path = shutil.which(cc) or cc
    try:
        done = subprocess.run([path, "--version"], capture_output=True, text=True, timeout=30)
        first = (done.stdout or done.stderr).strip().splitlines()[:1]
    except (OSError, subprocess.SubprocessError):
        first = []
    return f"{os.path.realpath(path)} {first[0] if first else ''}".strip()


def _sha256(path: Path) -> str:
    from ..safeio import sha256_file
    return sha256_file(path, "compiled loop library", max_bytes=64 << 20)


def _record_ok(lib: Path, key: str, cc_id: str | None) -> bool:
    """The record beside ``lib`` (``lib.json``) says it was built here from this source and
    flags (``key``), by this compiler (when one is present), and the library's bytes are
    the ones it recorded. A library with no record, or another's, is never loaded."""
    import json

    from ..safeio import FileRefused, read_regular
    try:
        rec = json.loads(read_regular(lib.with_suffix(".json"), "record", max_bytes=1 << 16))
        return (isinstance(rec, dict) and rec.get("source") == key and rec.get("library") == _sha256(lib)
                and (cc_id is None or rec.get("compiler") == cc_id))
    except (FileRefused, ValueError, OSError):
        return False


def _build(lib: Path, key: str, cc: str, cc_id: str) -> str:
    """Compile the library into ``lib`` with its record beside it; ``""`` or why not."""
    import json

    from ..outputs import OutputError, atomic_write
    try:
        fd, tmp = tempfile.mkstemp(prefix=".fastloop-", suffix=".so", dir=lib.parent)
        os.close(fd)
    except OSError as e:
        return f"cannot write the cache {lib.parent}: {e}"
    try:
        done = subprocess.run([cc, *_CFLAGS, str(SOURCE), "-o", tmp, "-lm"], capture_output=True,
                              text=True, timeout=120)
        if done.returncode != 0:
            return f"{cc} failed on {SOURCE.name}: {(done.stderr or done.stdout).strip()[:400]}"
        record = {"source": key, "compiler": cc_id, "library": _sha256(Path(tmp))}
        os.replace(tmp, lib)
        atomic_write(lib.with_suffix(".json"), json.dumps(record) + "\n")
    except (OSError, subprocess.SubprocessError, OutputError) as e:
        return f"{cc} failed on {SOURCE.name}: {e}"
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return ""


@functools.lru_cache(maxsize=None)
def _load(cache: str) -> tuple[ctypes.CDLL | None, str]:
    """Build (if not cached) and load the loop library: ``(dll, "")`` or ``(None, why not)``.

    The cache folder must be private (:func:`armcosim.safeio.private_dir`: made 0700, or
    refused when another user made it or it is open to others), and a cached library is
    loaded only if the record beside it names this source, this compiler and the library's
    own SHA-256 (issue 26: a ``.so`` with the predictable name, planted in a shared cache,
    was loaded silently); otherwise it is rebuilt.
    """
    from ..safeio import FileRefused, private_dir
    try:
        src = SOURCE.read_bytes()
    except OSError as e:
        return None, f"cannot read {SOURCE}: {e}"
    key = hashlib.sha256(src + " ".join(_CFLAGS).encode()).hexdigest()[:20]
    try:
        folder = private_dir(cache, "compiled-loop cache")
    except FileRefused as e:
        return None, str(e)
    lib = folder / f"fastloop-{key}-{platform.machine()}.so"
    cc = _compiler()
    cc_id = _compiler_id(cc) if cc else None
    if not (lib.is_file() and _record_ok(lib, key, cc_id)):
        if cc is None:
            return None, "no C compiler found ($CC, cc, gcc)"
        why = _build(lib, key, cc, cc_id)
        if why:
            return None, why
    try:
        dll = ctypes.CDLL(str(lib))
        fun = dll.fastloop_run
    except (OSError, AttributeError) as e:
        return None, f"cannot load {lib}: {e}"
    fun.restype = c_int
    fun.argtypes = [POINTER(FastRun), c_long, c_int, c_int]
    return dll, ""


def library() -> tuple[ctypes.CDLL | None, str]:
    """The compiled loop library for the current cache directory: ``(dll, "")`` or ``(None, reason)``."""
    return _load(str(_cache_dir()))


def _addr(f) -> int:
    return ctypes.cast(f, c_void_p).value


def why_not(host: LoopHost) -> str | None:
    """Why the run ``host`` describes cannot use the compiled loop (None: it can)."""
    if os.environ.get(ENV, "1").strip() == "0":
        return f"{ENV}=0"
    if host.python_work:
        return ("the compiled loop makes only the plan's FMI calls on numbers, and the Python loop also "
                + " and ".join(host.python_work))
    intervals = (max(1, int(o.interval)) for o in host.observers)        # as Execution.run reads them
    often = [i for i in intervals if i % host.chunk]
    if often:
        return ("an observer is notified at every step" if min(often) == 1 else
                f"an observer is notified every {min(often)} points (the compiled loop hands back every "
                f"{host.chunk})")
    for c in host.components:
        version, interface = getattr(c.info, "fmi_version", "2.0"), getattr(c.info, "interface", "cs")
        if version != "2.0" or interface != "cs" or getattr(c, "adapter", None) is not None:
            return f"{c.name} is not an FMI 2.0 co-simulation FMU (FMI {version}, {interface})"
        if not all(isinstance(c.fn.get(f), ctypes._CFuncPtr)
                   for f in ("fmi2DoStep", "fmi2GetReal", "fmi2SetReal", "fmi2GetInteger", "fmi2GetBoolean")):
            return f"{c.name}: its FMI functions are not the FMU's own C functions"
        if c.mult != 1:
            return f"{c.name} steps every {c.mult} communication steps (multirate)"
    return None


class FastLoop:
    """The compiled plan of one :class:`~armcosim.master.Execution` run.

    Use :meth:`create` (returns None, with a debug log line, when the system does not
    qualify), then :meth:`run` for each stretch of steps.  ``used`` is True once it made
    steps (the run's ``stepping_loop`` is then "compiled").
    """

    def __init__(self, host: LoopHost, dll, prop: Sequence[CompiledOp], adv: Sequence[CompiledOp], events,
                 rec: np.ndarray, every: int):
        self.host = host
        self.used = False
        self._fun = dll.fastloop_run
        self._keep: list = []
        self._phase_ops = {PH_ADVANCE: adv, PH_PROPAGATE: prop, PH_RECORD: host.record_ops}
        self._adv = self._ops(adv, step_ok=True)
        self._prop = self._ops(prop)
        self._rec_ops = self._ops([(r[0], None, r[1], r[2], r[3], r[4], False, None) for r in host.record_ops],
                                  record=True)
        self._events = sorted(events)
        exp = host.experiment
        S, E = host.store, host.extra
        self._spent = np.zeros(len(host.components))
        self._rec = rec
        r = self.r = FastRun()
        r.adv, r.nadv = self._adv, len(adv)
        r.prop, r.nprop = self._prop, len(prop)
        r.rec_ops, r.nrec_ops = self._rec_ops, len(host.record_ops)
        r.t_start, r.h, r.n_total, r.every = exp.start, exp.step, exp.n_steps, every
        r.S, r.nS = S.ctypes.data_as(POINTER(c_double)), len(S)
        r.E, r.nE = E.ctypes.data_as(POINTER(c_double)), len(E)
        assert rec.flags.c_contiguous and rec.dtype == np.float64 and rec.shape[1] == 1 + len(S) + len(E)
        r.rec, r.rec_rows = rec.ctypes.data_as(POINTER(c_double)), rec.shape[0]
        r.timing = 1
        r.spent = self._spent.ctypes.data_as(POINTER(c_double))
        if host.stop_flag is not None:
            r.stop = ctypes.pointer(host.stop_flag)

    # ------------------------------------------------------------------ building

    @classmethod
    def create(cls, host: LoopHost, prop: Sequence[CompiledOp], adv: Sequence[CompiledOp], events,
               rec: np.ndarray, every: int) -> "tuple[FastLoop | None, str | None]":
        """``(FastLoop, None)`` for a run's compiled plan, or ``(None, why not)`` (also logged at debug level)."""
        why = why_not(host)
        if why is None:
            dll, why = library()
            if dll is not None:
                try:
                    return cls(host, dll, prop, adv, events, rec, every), None
                except _NotHandled as e:
                    why = str(e)
        log.debug("compiled stepping loop not used (Python loop instead): %s", why)
        return None, why

    def _ops(self, compiled, *, step_ok: bool = False, record: bool = False):
        host = self.host
        S, E = host.store, host.extra
        arr = (FastOp * max(1, len(compiled)))()
        for o, (ci, pre, call, post, label, names, is_step, _buf) in zip(arr, compiled):
            c = host.components[ci]
            o.comp_index = ci
            if is_step:
                if not step_ok:
                    raise _NotHandled("a step outside the advance")
                o.kind, o.fn, o.comp, o.h = OP_STEP, _addr(c.fn["fmi2DoStep"]), c.cc.value, c.h.value
                continue
            if label not in ("fmi2GetReal", "fmi2SetReal", "fmi2GetInteger", "fmi2GetBoolean"):
                raise _NotHandled(f"{c.name}: {label} (the compiled loop sets Real variables only)")
            f, cc, vr, nn, ptr = call.func, *call.args
            if _addr(f) != _addr(c.fn[label]) or cc.value != c.cc.value:
                raise _NotHandled(f"{c.name}: {label} is not a direct FMI call")
            if label != "fmi2GetReal" and label != "fmi2SetReal":
                # functools.partial(S.put or E.put, idx, ibuf) after a get into the int32 buffer ibuf
                target = E if record else S
                if not (isinstance(post, functools.partial) and post.func == target.put and pre is None
                        and isinstance(post.args[1], np.ndarray) and post.args[1].dtype == np.int32
                        and post.args[1].ctypes.data == ctypes.cast(ptr, c_void_p).value):
                    raise _NotHandled(f"{c.name}: {label} with an unknown conversion")
                idx = np.ascontiguousarray(post.args[0], dtype=np.int64)
                self._keep.append((vr, ptr, idx))
                o.kind, o.fn, o.comp, o.vr, o.n = OP_GET_INT, _addr(f), cc.value, vr, nn.value
                o.ivalues = ctypes.cast(ptr, POINTER(c_int))
                o.index = idx.ctypes.data_as(POINTER(c_long))
                o.target = target.ctypes.data_as(POINTER(c_double))
                continue
            o.kind = OP_GET if label == "fmi2GetReal" else OP_SET
            o.fn, o.comp, o.vr, o.n = _addr(f), cc.value, vr, nn.value
            o.values = ctypes.cast(ptr, POINTER(c_double))
            self._keep.append((vr, ptr))
            if o.kind == OP_SET and pre is not None:       # functools.partial(S.take, src, None, buf)
                if not (isinstance(pre, functools.partial) and pre.func == S.take):
                    raise _NotHandled(f"{c.name}: {label} with an unknown gather")
                src = np.ascontiguousarray(pre.args[0], dtype=np.int64)
                self._keep.append(src)
                o.index = src.ctypes.data_as(POINTER(c_long))
            elif o.kind == OP_GET and post is not None:    # functools.partial(E.put, idx, buf)
                if not (record and isinstance(post, functools.partial) and post.func == E.put):
                    raise _NotHandled(f"{c.name}: {label} with an unknown scatter")
                idx = np.ascontiguousarray(post.args[0], dtype=np.int64)
                self._keep.append(idx)
                o.index = idx.ctypes.data_as(POINTER(c_long))
                o.target = E.ctypes.data_as(POINTER(c_double))
            elif pre is not None or post is not None:
                raise _NotHandled(f"{c.name}: {label} with a conversion step")
        if ctypes.sizeof(c_long) != 8:
            raise _NotHandled("C long is not 64 bits")
        return arr

    # ------------------------------------------------------------------ running

    def run(self, k: int, k_end: int) -> int:
        """Make the steps from point ``k`` up to ``k_end`` or the step before the next event's point.

        Returns the point reached.  An FMI error or a non-finite value raises the Python
        loop's StepError (the recording holds the same rows as the Python loop's would).
        """
        for e in self._events:             # the step onto an event's point is the Python loop's
            if e > k:
                k_end = min(k_end, e - 1)
                break
        if k_end <= k:
            return k
        host = self.host
        exp = host.experiment
        self.used = True
        r = self.r
        r.k = k
        r.nrec = host.rows()
        phase = op = 0
        spent = self._spent
        try:
            while True:
                st = self._fun(r, k_end, phase, op)
                host.set_rows(r.nrec)
                if st == 0:
                    return r.k
                kk = r.k
                t_step = exp.start + kk * exp.step
                t_point = exp.start + (kk + 1) * exp.step
                if st == -1:
                    host.nonfinite(kk, t_step, extra=False)
                if st == -2:
                    host.nonfinite(kk, t_step, extra=True)
                ci, _pre, _call, _post, label, names, is_step, *_ = self._entry(r.phase, r.op)
                if is_step:
                    hh = host.components[ci].h.value
                    host.fail(st, ci, f"fmi2DoStep(t={t_step:.9g}, h={hh:.9g})", (), t_step)
                else:   # a get/set of the advance (Gauss-Seidel) at t_k, of the propagation or record at t_k+1
                    host.fail(st, ci, label, names, t_step if r.phase == PH_ADVANCE else t_point)
                phase, op = r.phase, r.op + 1          # a warning: resume at the next call
        finally:
            for i, x in enumerate(spent):
                host.spent[i] += float(x)
            spent[:] = 0.0

    def _entry(self, phase: int, op: int) -> tuple:
        if phase == PH_RECORD:
            ci, call, post, label, names, *_ = self.host.record_ops[op]
            return (ci, None, call, post, label, names, False)
        return self._phase_ops[phase][op]


class _NotHandled(Exception):
    """The compiled plan has an op the C loop does not make."""
