"""Session fixtures: the FMUs are built once per test session into a temporary folder.

``fmu_dir`` builds every ``fmus/*_fmu.py`` with ``build_fmus.py`` (the same code path as
the README's first command) and puts the folder on ``ARMCOSIM_FMU_PATH`` so scenario files
resolve their FMUs there, not in a possibly stale ``build/fmus``.

Optional extras: a test that needs packages of an optional extra of ``pyproject.toml`` says
so with ``@pytest.mark.extra("hosts", "ecospy", "tbb")`` (the extra, then the distributions
it needs from it). Where one of them is not installed the test is skipped with a reason
naming the extra. With ``ARMCOSIM_REQUIRE_EXTRAS=1`` (set by ``.ci/run``, which installs
every extra) such a test fails instead, and so does any other test skipped because an
import failed (``pytest.importorskip``): CI always runs everything.
"""
from __future__ import annotations

import importlib.metadata
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

try:    # property-based tests: the same examples on every run (determinism), no example database
    from hypothesis import settings as _hypothesis_settings

    _hypothesis_settings.register_profile("armcosim", derandomize=True, database=None, deadline=None,
                                          print_blob=False)
    _hypothesis_settings.load_profile("armcosim")
except ImportError:        # the test extra is not installed; tests that need hypothesis say so
    pass
SCENARIOS = ROOT / "scenarios"

#: Set (to anything but "" or "0") by .ci/run: a skip for a missing package is a failure.
REQUIRE_EXTRAS = os.environ.get("ARMCOSIM_REQUIRE_EXTRAS", "") not in ("", "0")
_MISSING_MARKERS = ("missing the optional extra", "could not import")


def _installed(dist: str) -> bool:
    try:
        importlib.metadata.distribution(dist)
        return True
    except importlib.metadata.PackageNotFoundError:
        return False


def pytest_configure(config):
    """Ctrl-C acts during the session even when pytest was started with SIGINT ignored.

    A non-interactive shell starts a background job (``cmd &``) with SIGINT ignored, Python
    then keeps it ignored, and so does armcosim (deliberately, as under ``nohup``:
    armcosim.signals); the signal tests (tests/master/test_crash_safety.py,
    tests/sweep/test_sweep_crash_safety.py) send SIGINT to this process and to children, which
    inherit the disposition, and found nothing to interrupt. A handler set here is reset to
    the default in every child at exec, so the children get Python's KeyboardInterrupt too."""
    if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)
    # The same for the signals the tests send to children and expect to stop them (SIGHUP under
    # nohup, SIGQUIT in a background job, sometimes SIGTERM): ignored in this process as before
    # (a handler that does nothing), so that a hang-up still does not end the session, but a
    # handler is reset to the default at exec and SIG_IGN is not, so every child starts with the
    # default. Without this, tests/master/test_signals_any_moment.py failed under nohup (SIGHUP)
    # and in a background job (SIGQUIT): the child kept ignoring what the test sent it.
    for sig in (signal.SIGHUP, signal.SIGQUIT, signal.SIGTERM):
        if signal.getsignal(sig) is signal.SIG_IGN:
            signal.signal(sig, _ignored_here)


def _ignored_here(signum, frame):
    """Stands for SIG_IGN in this process and is reset to the default in its children (pytest_configure)."""


_SIGNALS = ("SIGINT", "SIGTERM", "SIGHUP", "SIGQUIT")


@pytest.fixture(autouse=True)
def _signal_dispositions_unchanged(request):
    """Each test leaves this process's handlers of SIGINT, SIGTERM, SIGHUP and SIGQUIT as it found
    them: they are put back after it, and a test that changed them is named in a warning. A
    handler left at SIG_IGN is inherited by every later child, and the signal tests'
    children then ignored what they were sent (exit 0 instead of 128 + signal: three of
    tests/master/test_signals_any_moment.py failed so in a full run, not alone)."""
    sigs = [getattr(signal, n) for n in _SIGNALS if hasattr(signal, n)]
    before = {sig: signal.getsignal(sig) for sig in sigs}
    yield
    changed = [sig for sig in sigs if signal.getsignal(sig) != before[sig]]
    for sig in changed:
        if before[sig] is not None:
            signal.signal(sig, before[sig])
    if changed:
        import warnings
        warnings.warn(f"{request.node.nodeid} left the handler of "
                      f"{', '.join(signal.Signals(s).name for s in changed)} changed (put back)", stacklevel=1)


@pytest.hookimpl(tryfirst=True)
def pytest_runtest_setup(item):
    """Skip (or, under ``ARMCOSIM_REQUIRE_EXTRAS``, fail) a test whose ``extra`` marker names
    a distribution that is not installed, before any fixture runs."""
    for mark in item.iter_markers("extra"):
        extra, *dists = mark.args
        missing = [d for d in dists if not _installed(d)]
        if missing:
            reason = (f"missing the optional extra '{extra}' (pip install -e '.[{extra}]'): "
                      f"{', '.join(missing)} not installed")
            if REQUIRE_EXTRAS:
                pytest.fail(reason + " [ARMCOSIM_REQUIRE_EXTRAS is set]", pytrace=False)
            pytest.skip(reason)


def _skip_reason(report) -> str:
    lr = report.longrepr
    return lr[2] if isinstance(lr, tuple) and len(lr) == 3 else str(lr)


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    """Under ``ARMCOSIM_REQUIRE_EXTRAS`` a skip for a missing package is a failure."""
    outcome = yield
    report = outcome.get_result()
    if REQUIRE_EXTRAS and report.skipped and any(m in _skip_reason(report) for m in _MISSING_MARKERS):
        report.outcome = "failed"
        report.longrepr = f"skipped for a missing package under ARMCOSIM_REQUIRE_EXTRAS: {_skip_reason(report)}"


@pytest.hookimpl(hookwrapper=True)
def pytest_make_collect_report(collector):
    """The same for a whole module skipped at import (``pytest.importorskip`` at top level)."""
    outcome = yield
    report = outcome.get_result()
    if REQUIRE_EXTRAS and report.skipped and any(m in _skip_reason(report) for m in _MISSING_MARKERS):
        report.outcome = "failed"
        report.longrepr = f"skipped for a missing package under ARMCOSIM_REQUIRE_EXTRAS: {_skip_reason(report)}"


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory) -> Path:
    """Folder with freshly built FMUs (the pythonfmu ones and the C plant)."""
    out = tmp_path_factory.mktemp("fmus")
    # in a fresh interpreter, as the README runs it: once a pythonfmu FMU has run in this
    # process, `pythonfmu` in sys.modules is the copy bundled in that FMU (no binaries)
    done = subprocess.run([sys.executable, str(ROOT / "build_fmus.py"), "--out", str(out), "--quiet"],
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, f"build_fmus.py failed:\n{done.stdout}\n{done.stderr}"
    old = os.environ.get("ARMCOSIM_FMU_PATH")
    os.environ["ARMCOSIM_FMU_PATH"] = str(out) + (os.pathsep + old if old else "")
    yield out
    if old is None:
        os.environ.pop("ARMCOSIM_FMU_PATH", None)
    else:
        os.environ["ARMCOSIM_FMU_PATH"] = old


@pytest.fixture
def drawn_figures(monkeypatch):
    """``record(module) -> dict``: patches ``module.save_figure`` so that every figure saved
    through it is kept as ``{file name: {"suptitle": str, "axes": [(title, xlabel, ylabel), ...]}}``
    in the dict returned (then written as usual)."""
    def record(module) -> dict:
        seen: dict = {}
        save = module.save_figure

        def keep(fig, out_dir, name):
            seen[name] = {"suptitle": fig._suptitle.get_text() if fig._suptitle else "",
                          "axes": [(ax.get_title(), ax.get_xlabel(), ax.get_ylabel()) for ax in fig.axes]}
            return save(fig, out_dir, name)
        monkeypatch.setattr(module, "save_figure", keep)
        return seen
    return record


@pytest.fixture(scope="session")
def scenarios_dir() -> Path:
    return SCENARIOS


_BLOCK_PACKAGE = """
import sys, importlib.abc
class Block(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path, target=None):
        if name == "armcosim" or name.startswith("armcosim."):
            raise ImportError("armcosim must not be importable here: " + name)
        return None
sys.meta_path.insert(0, Block())
from fmpy import extract, simulate_fmu
folder, work = sys.argv[1], sys.argv[2]
# extract into folders that outlive the process's FMU instances: pythonfmu keeps the
# modules it imported from an FMU's resources, and crashes the next instantiation if
# that folder was deleted (fmpy's simulate_fmu deletes its own temporary extraction)
"""


@pytest.fixture
def run_without_package(fmu_dir, tmp_path):
    """``run_without_package(body)``: run ``body`` in a fresh interpreter in which importing
    armcosim raises (only fmpy, numpy and the FMUs), with ``folder`` (the built FMUs), ``work``
    (a scratch folder), ``extract`` and ``simulate_fmu`` defined; asserts it printed
    ``self-contained OK`` and exited 0 (principle 7 of STYLE.md)."""
    import textwrap

    def run(body: str) -> None:
        script = tmp_path / "probe.py"
        script.write_text(_BLOCK_PACKAGE + textwrap.dedent(body) + '\nprint("self-contained OK")\n')
        out = subprocess.run([sys.executable, str(script), str(fmu_dir), str(tmp_path)],
                             capture_output=True, text=True, cwd=tmp_path, timeout=120)
        assert out.returncode == 0, out.stdout + out.stderr
        assert "self-contained OK" in out.stdout
    return run


# ------------------------------------------------------------------ one FMU through fmpy's C API
class Driver:
    """One instance of an FMU, variables by name, the FMU logger collected in ``messages``."""

    def __init__(self, path: Path, name: str, unzip: Path, *, stop: float | None = None):
        import fmpy.fmi2 as F
        from fmpy import extract, read_model_description
        from fmpy.fmi2 import FMU2Slave
        self.md = read_model_description(str(path))
        self.var = {v.name: v for v in self.md.modelVariables}
        self.messages: list[str] = []
        self.poisoned = False

        def logger(env, inst, status, cat, msg):
            self.messages.append(msg.decode())
        cb = F.fmi2CallbackFunctions()
        cb.logger = F.fmi2CallbackLoggerTYPE(logger)
        cb.allocateMemory = F.fmi2CallbackAllocateMemoryTYPE(F.calloc)
        cb.freeMemory = F.fmi2CallbackFreeMemoryTYPE(F.free)
        self._cb = cb
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=extract(str(path), unzipdir=str(unzip)),
                             modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)
        self.fmu.instantiate(loggingOn=True, callbacks=cb)
        self.fmu.setupExperiment(startTime=0.0, stopTime=stop)
        self.fmu.enterInitializationMode()

    def set(self, mapping: dict) -> None:
        for name, value in mapping.items():
            v = self.var[name]
            {"Real": self.fmu.setReal, "Integer": self.fmu.setInteger,
             "Boolean": self.fmu.setBoolean}[v.type]([v.valueReference], [value])

    def get(self, *names: str) -> list[float]:
        return self.fmu.getReal([self.var[n].valueReference for n in names])

    def free(self) -> None:
        # pythonfmu 0.7 releases a slave's Python objects when an exception escapes it and
        # again in fmi2FreeInstance, which corrupts memory: such an instance is leaked
        # (``poisoned``), as the master does
        if not self.poisoned:
            self.fmu.freeInstance()


@pytest.fixture
def driver(fmu_dir, tmp_path):
    """``driver(model, stop=None)``: a :class:`Driver` of ``fmu_dir/model.fmu`` in
    initialisation mode, freed after the test (unless ``poisoned``)."""
    made = []

    def make(model: str, *, stop: float | None = None) -> Driver:
        d = Driver(fmu_dir / f"{model}.fmu", f"{model}_{len(made)}", tmp_path / f"u{len(made)}", stop=stop)
        made.append(d)
        return d
    yield make
    for d in made:
        d.free()
