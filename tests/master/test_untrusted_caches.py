"""Cache folders on a shared machine (issue 26): the compiled-loop cache and host-env's ecos
folder are private (0700, this user's) and what is loaded from them is checked.

Oracles: a marker file that a planted library's constructor would create (it must not
exist), the file modes, and the library's own behaviour (it must still run a loop).
"""
from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import pytest

from armcosim.master import fastloop

PLANTED = r"""
#include <fcntl.h>
#include <unistd.h>
__attribute__((constructor)) static void planted(void) { close(open("%s", O_CREAT | O_WRONLY, 0600)); }
int fastloop_run(void) { return 0; }
"""


@pytest.fixture
def cache(tmp_path, monkeypatch) -> Path:
    if not shutil.which("gcc"):
        pytest.skip("gcc builds the loop library")
    folder = tmp_path / "cache"
    monkeypatch.setenv("ARMCOSIM_FASTLOOP_CACHE", str(folder))
    fastloop._load.cache_clear()
    yield folder
    fastloop._load.cache_clear()


def _planted_library(tmp_path: Path, marker: Path) -> Path:
    src = tmp_path / "planted.c"
    src.write_text(PLANTED % marker)
    out = tmp_path / "planted.so"
    subprocess.run(["gcc", "-shared", "-fPIC", "-o", str(out), str(src)], check=True, capture_output=True)
    return out


@pytest.mark.unit
def test_the_loop_cache_is_made_private(cache):
    dll, why = fastloop.library()
    assert dll is not None, why
    assert (os.stat(cache).st_mode & 0o777) == 0o700
    libs = list(cache.glob("fastloop-*.so"))
    assert len(libs) == 1 and libs[0].with_suffix(".json").is_file()


@pytest.mark.unit
@pytest.mark.skipif(os.name != "posix", reason="file modes")
def test_a_loop_cache_open_to_others_is_not_used(cache):
    cache.mkdir(mode=0o700)
    os.chmod(cache, 0o777)                  # another user's umask 000, or a shared cache
    dll, why = fastloop.library()
    assert dll is None and "open to other users (mode 777)" in why, why
    assert not list(cache.iterdir())        # nothing built or loaded there


@pytest.mark.unit
@pytest.mark.parametrize("record", ["kept", "removed"])
def test_a_library_planted_under_the_predictable_name_is_never_loaded(record, cache, tmp_path):
    """Before: any ``.so`` with the predictable name was loaded, silently. Now its SHA-256
    must be the one recorded beside it at build time; otherwise the loop is rebuilt."""
    import sys
    # built by another process (this one must not have the genuine library mapped under that name)
    done = subprocess.run([sys.executable, "-c", "from armcosim.master import fastloop; print(fastloop.library()[1])"],
                          capture_output=True, text=True, env={**os.environ, "ARMCOSIM_FASTLOOP_CACHE": str(cache)})
    assert done.returncode == 0 and not done.stdout.strip(), done.stdout + done.stderr
    lib = next(cache.glob("fastloop-*.so"))
    marker = tmp_path / "planted-ran"
    os.replace(_planted_library(tmp_path, marker), lib)
    if record == "removed":
        lib.with_suffix(".json").unlink()
    fastloop._load.cache_clear()
    dll, why = fastloop.library()
    assert dll is not None, why
    assert not marker.exists(), "the planted library was loaded"
    assert lib.read_bytes() != _planted_library(tmp_path, tmp_path / "other").read_bytes()


@pytest.mark.unit
@pytest.mark.skipif(os.name != "posix", reason="file modes")
def test_host_env_refuses_an_ecos_folder_others_can_write(tmp_path):
    import importlib.util
    if importlib.util.find_spec("ecospy") is None:
        pytest.skip("the hosts extra (ecospy) is not installed")
    from armcosim.master.fmi.hostenv import HostEnvError, ecos_executable
    folder = tmp_path / "ecos"
    folder.mkdir()
    os.chmod(folder, 0o777)
    with pytest.raises(HostEnvError, match=r"open to other users \(mode 777\)"):
        ecos_executable(folder)
    if os.geteuid() == 0:
        os.chmod(folder, 0o700)
        os.chown(folder, 65534, 65534)
        with pytest.raises(HostEnvError, match="belongs to another user"):
            ecos_executable(folder)
    fresh = ecos_executable(tmp_path / "fresh")
    assert (os.stat(fresh.parent).st_mode & 0o777) == 0o700 and os.access(fresh, os.X_OK)
