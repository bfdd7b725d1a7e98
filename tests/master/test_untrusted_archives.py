"""Untrusted archives (issue 18): an SSP or FMU cannot write outside its extraction folder,
and a zip bomb is refused before more than the cap is written.

Each attack is an archive built here with :mod:`zipfile` holding a real, valid FMU (the
C test FMUs) under a hostile entry name. The oracle is the filesystem itself: the target
paths the names point at, and the whole tree of a private temp folder (``TMPDIR``/
``tempfile.tempdir``) and of the test's folder, listed before and after.
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path

import pytest

from armcosim import archive, cli
from armcosim.archive import ArchiveError, safe_name
from testfmus.scenarios import source_into

pytestmark = pytest.mark.integration

SCENARIO = source_into("g", "CGain.fmu", stop=0.1, step=0.05)

SSD = """<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription version="1.0" name="evil"
    xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon">
  <ssd:System name="evil">
    <ssd:Elements>
      <ssd:Component name="src" type="application/x-fmu-sharedlibrary" source="{src}"/>
      <ssd:Component name="g" type="application/x-fmu-sharedlibrary" source="resources/CGain.fmu"/>
    </ssd:Elements>
    <ssd:Connections>
      <ssd:Connection startElement="src" startConnector="y" endElement="g" endConnector="u"/>
    </ssd:Connections>
  </ssd:System>
  <ssd:DefaultExperiment startTime="0" stopTime="0.1"/>
</ssd:SystemStructureDescription>
"""


def tree(root: Path) -> set[str]:
    """Every path below ``root`` (relative), folders included."""
    out = set()
    for dirpath, dirnames, filenames in os.walk(root):
        for n in dirnames + filenames:
            out.add(os.path.relpath(os.path.join(dirpath, n), root))
    return out


@pytest.fixture
def jail(tmp_path, monkeypatch):
    """A layout to attack: ``tmp_path/work`` is the cwd, ``tmp_path/tmp`` the temp folder.

    The hostile names point into ``tmp_path/escape`` (``../``), at an absolute path in it,
    and at ``/proc/self/cwd/`` (the working folder).
    """
    work, tmp = tmp_path / "work", tmp_path / "tmp"
    for d in (work, tmp, tmp_path / "escape"):
        d.mkdir()
    monkeypatch.chdir(work)
    monkeypatch.setattr(tempfile, "tempdir", str(tmp))
    monkeypatch.setenv("TMPDIR", str(tmp))
    return tmp_path


def hostile_names(jail: Path) -> dict[str, str]:
    """Entry names that point outside any extraction folder (deep ``../`` reaches ``/``)."""
    up = "../" * 30
    return {
        "dotdot": f"{up}{str(jail / 'escape')[1:]}/dotdot.fmu",
        "absolute": f"{jail / 'escape'}/absolute.fmu",
        "proc_cwd": "/proc/self/cwd/proc_cwd.fmu",
        "backslash": "..\\..\\..\\..\\..\\..\\..\\backslash.fmu",
        "drive": "C:/evil/drive.fmu",
    }


def landing_spots(jail: Path, name: str) -> list[Path]:
    """Where a write through that name would land."""
    return [jail / "escape" / f"{name}.fmu", jail / "work" / f"{name}.fmu", Path("/") / f"{name}.fmu",
            jail / f"{name}.fmu", jail / "tmp" / f"{name}.fmu"]


def evil_ssp(path: Path, fmu_dir: Path, entry: str) -> Path:
    """An SSP whose component ``src`` has ``source=entry`` and holds a valid FMU under that name."""
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("SystemStructure.ssd", SSD.format(src=entry.replace("&", "&amp;")))
        z.write(fmu_dir / "CGain.fmu", "resources/CGain.fmu")
        z.writestr(zipfile.ZipInfo(entry), (fmu_dir / "CSource.fmu").read_bytes())
    return path


def evil_fmu(path: Path, fmu_dir: Path, entry: str) -> Path:
    """A copy of CSource.fmu (otherwise valid) with one extra entry named ``entry``."""
    with zipfile.ZipFile(fmu_dir / "CSource.fmu") as src, zipfile.ZipFile(path, "w") as z:
        for info in src.infolist():
            z.writestr(info, src.read(info))
        z.writestr(zipfile.ZipInfo(entry), b"payload\n")
    return path


def run_cli(argv, capsys) -> tuple[int, str]:
    code = cli.main([str(a) for a in argv])
    err = capsys.readouterr().err
    return code, err


def commands(target: Path, out: Path) -> dict[str, list]:
    return {"validate": ["validate", target],
            "run": ["run", target, "--out", out / "run", "--no-progress"],
            "sweep": ["sweep", target, "--vary", "g.k=1:2:1", "--workers", "0", "--out", out / "sweep",
                      "--no-progress"],
            "export-ssp": ["export-ssp", target, "-o", out / "x.ssp"]}


# ------------------------------------------------------------------------------ unit


@pytest.mark.unit
@pytest.mark.parametrize("name", ["../x", "a/../../x", "/etc/x", "/proc/self/cwd/x", "..\\x", "a\\b", "C:/x",
                                  "c:x", "", "./", "a/\0b", ".."])
def test_unsafe_names(name):
    assert safe_name(name) is None


@pytest.mark.unit
def test_safe_names_are_normalised():
    assert safe_name("./resources//a.fmu") == "resources/a.fmu"
    assert safe_name("binaries/linux64/x.so") == "binaries/linux64/x.so"
    assert safe_name("a..b/c..") == "a..b/c.."          # dots inside a name are fine


@pytest.mark.unit
def test_limits_from_environment_and_set_limits(monkeypatch):
    monkeypatch.setenv("ARMCOSIM_MAX_ARCHIVE_BYTES", "3M")
    monkeypatch.setenv("ARMCOSIM_MAX_ARCHIVE_ENTRIES", "17")
    assert archive.get_limits() == archive.Limits(max_bytes=3 << 20, max_entries=17, max_text_bytes=128 << 20)
    archive.set_limits(max_entries=5)
    try:
        assert archive.get_limits().max_entries == 5
    finally:
        archive.set_limits(max_entries=None)
    monkeypatch.setenv("ARMCOSIM_MAX_ARCHIVE_BYTES", "lots")
    with pytest.raises(ArchiveError, match="ARMCOSIM_MAX_ARCHIVE_BYTES"):
        archive.get_limits()


# ------------------------------------------------------------------------ zip-slip


@pytest.mark.parametrize("kind", ["dotdot", "absolute", "proc_cwd", "backslash", "drive"])
def test_hostile_ssp_is_refused_by_every_command(kind, jail, fmu_dir, capsys):
    entry = hostile_names(jail)[kind]
    ssp = evil_ssp(jail / "work" / "evil.ssp", fmu_dir, entry)
    before = tree(jail)
    for cmd, argv in commands(ssp, jail / "out").items():
        code, err = run_cli(argv, capsys)
        assert code == 2, (cmd, err)
        lines = err.strip().splitlines()
        assert len(lines) == 1 and "unsafe entry name" in err and "Traceback" not in err, (cmd, err)
        for spot in landing_spots(jail, kind):
            assert not spot.exists(), (cmd, spot)
    # nothing new anywhere in the test's folders (cwd, temp folder, escape target)
    assert tree(jail) - before <= {"out"}, tree(jail) - before
    assert not (jail / "out").exists() or tree(jail / "out") <= {"sweep"}
    assert tree(jail / "tmp") == set()


@pytest.mark.parametrize("kind", ["dotdot", "absolute", "proc_cwd", "backslash"])
def test_hostile_fmu_is_refused_by_every_command(kind, jail, fmu_dir, capsys):
    entry = hostile_names(jail)[kind]
    work = jail / "work"
    evil_fmu(work / "CSource.fmu", fmu_dir, entry)
    (work / "CGain.fmu").write_bytes((fmu_dir / "CGain.fmu").read_bytes())
    (work / "s.toml").write_text(SCENARIO)
    before = tree(jail)
    for cmd, argv in commands(work / "s.toml", jail / "out").items():
        code, err = run_cli(argv, capsys)
        assert code == 2, (cmd, err)
        assert "unsafe entry name" in err and "CSource.fmu" in err and "Traceback" not in err, (cmd, err)
        assert len(err.strip().splitlines()) <= 2, err     # the header line and the one problem
        for spot in landing_spots(jail, kind):
            assert not spot.exists(), (cmd, spot)
    assert tree(jail) - before <= {"out"}
    assert tree(jail / "tmp") == set()


@pytest.mark.parametrize("kind", ["dotdot", "absolute", "proc_cwd", "backslash"])
def test_master_extraction_refuses_a_hostile_fmu(kind, jail, fmu_dir):
    """The extraction the master runs (also reached without validation) refuses it on its own."""
    fmu = evil_fmu(jail / "work" / "evil.fmu", fmu_dir, hostile_names(jail)[kind])
    dest = jail / "tmp" / "x"
    with pytest.raises(ArchiveError, match="unsafe entry name"):
        archive.extract_fmu(fmu, dest)
    assert not dest.exists()
    for spot in landing_spots(jail, kind):
        assert not spot.exists()


def test_a_planted_symlink_is_not_followed(jail, fmu_dir):
    """Two entries ``a`` (a symlink entry) and ``a/x``: refused; a symlink entry alone is a plain file."""
    fmu = jail / "work" / "link.fmu"
    with zipfile.ZipFile(fmu, "w") as z:
        info = zipfile.ZipInfo("resources/link")
        info.external_attr = (0o120777 << 16)
        z.writestr(info, str(jail / "escape"))
        z.writestr("resources/link/x", b"x")
    with pytest.raises(ArchiveError, match="both as a file and as a folder"):
        archive.extract_fmu(fmu, jail / "tmp" / "x")
    assert tree(jail / "escape") == set()
    with zipfile.ZipFile(fmu, "w") as z:
        z.writestr(info, str(jail / "escape"))
    dest = archive.extract_fmu(fmu, jail / "tmp" / "y")
    assert not (dest / "resources" / "link").is_symlink()
    assert (dest / "resources" / "link").read_text() == str(jail / "escape")


def test_duplicate_names_are_refused(jail):
    fmu = jail / "work" / "dup.fmu"
    with zipfile.ZipFile(fmu, "w") as z:
        z.writestr("a/b", b"1")
        z.writestr("a//b", b"2")
    with pytest.raises(ArchiveError, match="two different entries for 'a/b' \\(spelt 'a/b' and 'a//b'\\)"):
        archive.extract_fmu(fmu, jail / "tmp" / "x")


def test_identical_duplicates_are_accepted_differing_ones_named_once(jail):
    """The Reference FMUs (CMake) store extra/ twice with the same bytes; fmpy runs them, so do we."""
    import warnings
    fmu = jail / "work" / "twice.fmu"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")          # zipfile warns of a duplicate name as it writes
        with zipfile.ZipFile(fmu, "w") as z:
            for _ in range(2):
                z.writestr("extra/", b"")
                z.writestr("extra/x.csv", b"time,x\n0,1\n")
    dest = archive.extract_fmu(fmu, jail / "tmp" / "x")
    assert (dest / "extra" / "x.csv").read_bytes() == b"time,x\n0,1\n"
    bad = jail / "work" / "differ.fmu"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with zipfile.ZipFile(bad, "w") as z:
            z.writestr("extra/x.csv", b"1")
            z.writestr("extra/x.csv", b"2")     # same size: the bytes, not the length, differ
    with pytest.raises(ArchiveError) as e:
        archive.extract_fmu(bad, jail / "tmp" / "y")
    assert str(e.value).count("extra/x.csv") == 1 and "two different entries" in str(e.value)


# ---------------------------------------------------------------------------- bombs

CAP = 4 << 20        # the test's cap (the default is 1 GiB)


def zeros_entry(z: zipfile.ZipFile, name: str, size: int, *, claim: int | None = None) -> None:
    """A deflated entry of ``size`` zero bytes; ``claim`` rewrites the size its headers state."""
    info = zipfile.ZipInfo(name)
    info.compress_type = zipfile.ZIP_DEFLATED
    with z.open(info, "w", force_zip64=True) as f:
        block = bytes(1 << 20)
        for _ in range(size >> 20):
            f.write(block)
    if claim is not None:
        z.getinfo(name).file_size = claim


def bomb_fmu(path: Path, fmu_dir: Path, size: int) -> Path:
    with zipfile.ZipFile(fmu_dir / "CSource.fmu") as src, \
            zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
        for info in src.infolist():
            z.writestr(info, src.read(info))
        zeros_entry(z, "resources/zeros.bin", size)
    return path


@pytest.fixture
def small_cap(monkeypatch):
    monkeypatch.setenv("ARMCOSIM_MAX_ARCHIVE_BYTES", str(CAP))


def test_bomb_ssp_is_refused_before_writing(jail, fmu_dir, capsys, small_cap):
    ssp = jail / "work" / "bomb.ssp"
    with zipfile.ZipFile(ssp, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("SystemStructure.ssd", SSD.format(src="resources/CSource.fmu"))
        z.write(fmu_dir / "CGain.fmu", "resources/CGain.fmu")
        zeros_entry(z, "resources/CSource.fmu", 64 << 20)
    assert ssp.stat().st_size < 200_000
    for cmd, argv in commands(ssp, jail / "out").items():
        code, err = run_cli(argv, capsys)
        assert code == 2 and len(err.strip().splitlines()) == 1, (cmd, err)
        assert "would inflate to 64 MiB" in err and f"limit of 4 MiB ({CAP} bytes)" in err, err
        assert "ARMCOSIM_MAX_ARCHIVE_BYTES" in err
    assert tree(jail / "tmp") == set()


def test_nested_bomb_fmu_inside_an_ssp_is_refused(jail, fmu_dir, capsys, small_cap):
    """The SSP is small; the FMU inside it inflates past the cap when the master extracts it."""
    bomb = bomb_fmu(jail / "bomb.fmu", fmu_dir, 64 << 20)
    ssp = jail / "work" / "nested.ssp"
    with zipfile.ZipFile(ssp, "w") as z:       # stored: the SSP itself stays under the cap
        z.writestr("SystemStructure.ssd", SSD.format(src="resources/CSource.fmu"))
        z.write(fmu_dir / "CGain.fmu", "resources/CGain.fmu")
        z.write(bomb, "resources/CSource.fmu")
    for cmd, argv in commands(ssp, jail / "out").items():
        code, err = run_cli(argv, capsys)
        assert code == 2 and "would inflate to" in err and "Traceback" not in err, (cmd, err)
    assert tree(jail / "tmp") == set()


def test_bomb_fmu_lying_headers_stop_at_the_cap(jail, fmu_dir, small_cap):
    """Headers that claim a small size do not get more than the cap written."""
    fmu = jail / "work" / "liar.fmu"
    with zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("modelDescription.xml", b"<x/>")
        zeros_entry(z, "resources/zeros.bin", 16 << 20, claim=1000)
    with pytest.raises(ArchiveError):
        archive.extract_fmu(fmu, jail / "tmp" / "x")
    assert tree(jail / "tmp") == set()


def test_bomb_fmu_is_refused_by_the_master_extraction(jail, fmu_dir, small_cap):
    bomb = bomb_fmu(jail / "work" / "bomb.fmu", fmu_dir, 64 << 20)
    with pytest.raises(ArchiveError, match=r"would inflate to 64 MiB \(\d+ bytes\), more than the limit of 4 MiB"):
        archive.extract_fmu(bomb, jail / "tmp" / "x")
    assert tree(jail / "tmp") == set()


def test_entry_count_cap(jail, monkeypatch):
    monkeypatch.setenv("ARMCOSIM_MAX_ARCHIVE_ENTRIES", "50")
    fmu = jail / "work" / "many.fmu"
    with zipfile.ZipFile(fmu, "w") as z:
        for i in range(51):
            z.writestr(f"resources/{i}", b"")
    with pytest.raises(ArchiveError, match="51 entries, more than the limit of 50"):
        archive.extract_fmu(fmu, jail / "tmp" / "x")


def test_big_ssd_and_ssv_are_refused_without_reading_them(jail, fmu_dir, capsys, monkeypatch):
    monkeypatch.setenv("ARMCOSIM_MAX_TEXT_BYTES", "1M")
    ssp = jail / "work" / "bigssd.ssp"
    with zipfile.ZipFile(ssp, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("SystemStructure.ssd", SSD.format(src="resources/CSource.fmu").replace(
            "<ssd:System ", "<!--" + " " * (8 << 20) + "-->\n  <ssd:System "))
    code, err = run_cli(["validate", ssp], capsys)
    assert code == 2 and "SystemStructure.ssd in the SSP is larger than the limit of 1 MiB" in err, err
    assert "ARMCOSIM_MAX_TEXT_BYTES" in err


# -------------------------------------------------------------------- signals, cleanup


def test_sigterm_during_a_run_leaves_no_extraction_behind(jail, fmu_dir):
    """A long run of an SSP, SIGTERM once it runs: exit, and the temp folder is empty."""
    ssp = jail / "work" / "ok.ssp"
    with zipfile.ZipFile(ssp, "w") as z:
        z.writestr("SystemStructure.ssd", SSD.format(src="resources/CSource.fmu").replace(
            'stopTime="0.1"', 'stopTime="2000"'))
        z.write(fmu_dir / "CGain.fmu", "resources/CGain.fmu")
        z.write(fmu_dir / "CSource.fmu", "resources/CSource.fmu")
    env = dict(os.environ, TMPDIR=str(jail / "tmp"), PYTHONPATH=os.pathsep.join(sys.path))
    p = subprocess.Popen([sys.executable, "-c", "import sys; from armcosim.cli import main; sys.exit(main())",
                          "run", str(ssp), "--out", str(jail / "out"), "--step", "0.001", "--no-progress"],
                         env=env, cwd=jail / "work", stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:       # wait until both FMUs are extracted by the master
        found = [d for d in (jail / "tmp").glob("armcosim-fmus-*/*") if d.is_dir()]
        if len(found) == 2 or p.poll() is not None:
            break
        time.sleep(0.1)
    assert len(found) == 2, (tree(jail / "tmp"), p.poll() is None or p.communicate())
    assert any((jail / "tmp").glob("armcosim-ssp-*"))
    time.sleep(0.5)
    p.send_signal(signal.SIGTERM)
    out, err = p.communicate(timeout=60)
    assert p.returncode != 0 and "Traceback" not in err, err
    assert tree(jail / "tmp") == set()
