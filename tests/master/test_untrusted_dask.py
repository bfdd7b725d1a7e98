"""``sweep --dask-local`` on a shared machine (issue 18): nothing answers on a non-loopback
address, no other process can attach a client, no port stays open after the sweep.

Oracles: the operating system's list of listening sockets of this process and its children
(psutil), and plain TCP connections to this machine's non-loopback IPv4 address.
"""
from __future__ import annotations

import socket
import subprocess
import sys
import tempfile
import urllib.error
import urllib.request

import pytest

pytestmark = pytest.mark.integration

_EXTRA = "missing the optional extra 'sweep' (pip install -e '.[sweep]'): {} not installed"
distributed = pytest.importorskip("distributed", reason=_EXTRA.format("distributed"))
psutil = pytest.importorskip("psutil", reason=_EXTRA.format("psutil (a dependency of distributed)"))

from armcosim.sweep import runner as sw  # noqa: E402
from testfmus.scenarios import source_into  # noqa: E402

SCENARIO = source_into("g", "CGain.fmu", stop=0.1, step=0.05)


def listening() -> list[tuple[str, int]]:
    """(ip, port) of every listening TCP socket of this process and its children."""
    me = psutil.Process()
    out = []
    for p in [me] + me.children(recursive=True):
        try:
            conns = p.net_connections(kind="inet")
        except psutil.Error:
            continue
        out += [(c.laddr.ip, c.laddr.port) for c in conns if c.status == psutil.CONN_LISTEN]
    return out


def non_loopback_ipv4() -> str | None:
    for addrs in psutil.net_if_addrs().values():
        for a in addrs:
            if a.family == socket.AF_INET and not a.address.startswith("127."):
                return a.address
    return None


def answers(ip: str, port: int) -> bool:
    try:
        with socket.create_connection((ip, port), timeout=2):
            return True
    except OSError:
        return False


def test_local_cluster_is_loopback_only_and_closed_afterwards():
    from distributed import Client, LocalCluster
    before = set(listening())
    cluster = sw._local_cluster(LocalCluster, 2)
    try:
        ports = [a for a in listening() if a not in before]
        assert len(ports) >= 3, ports            # scheduler, 2 workers (and their HTTP servers)
        assert all(ip == "127.0.0.1" for ip, _ in ports), ports
        ip = non_loopback_ipv4()
        if ip is not None:                       # this machine has one: nothing answers there
            assert not [p for _, p in ports if answers(ip, p)]
        assert all(answers("127.0.0.1", p) for _, p in ports)   # the check above can fail
        # the dashboard is off: its HTTP server answers /status with 404, on loopback only
        dash = cluster.scheduler.http_server.port
        with pytest.raises(urllib.error.HTTPError) as e:
            urllib.request.urlopen(f"http://127.0.0.1:{dash}/status", timeout=5)
        assert e.value.code == 404
        # another process with no credentials, or its own, cannot attach a client
        assert cluster.scheduler_address.startswith("tls://127.0.0.1:")
        # (each from a process of its own, as an attacker is: in this process a refused Client once left
        # the next Client's loop thread start waiting forever, the suite's hang of issue 31)
        assert not _attaches(cluster.scheduler_address, "none")
        assert not _attaches(cluster.scheduler_address, "own")
        with Client(cluster, security=cluster.security) as c:    # the sweep's own client works
            assert c.submit(pow, 2, 10).result(timeout=120) == 1024
    finally:
        cluster.close()
    assert set(listening()) <= before


_ATTACH = r"""
import sys
from distributed import Client
from distributed.security import Security
kw = {"security": Security.temporary()} if sys.argv[2] == "own" else {}
try:
    c = Client(sys.argv[1], timeout=3, **kw)
except Exception as e:
    print("refused:", type(e).__name__)
    sys.exit(0)
print("attached")
c.close()
"""


def _attaches(address: str, credentials: str) -> bool:
    """Whether a client in another process, with no credentials ("none") or its own ("own"), attaches to
    the scheduler at ``address``: it prints "attached" only when its Client came up. One that has not
    come up in 60 s has not attached either."""
    try:
        done = subprocess.run([sys.executable, "-c", _ATTACH, address, credentials], capture_output=True,
                              text=True, timeout=60)
    except subprocess.TimeoutExpired:
        return False
    return "attached" in done.stdout.split()


def test_dask_scratch_is_private_even_when_another_user_made_the_shared_one(tmp_path, fmu_dir, monkeypatch):
    """Another user made ``$TMPDIR/dask-scratch-space`` first, open to all, with a lock-file
    name linked to a victim file. Before: dask used it and truncated the victim to 0 bytes.
    Now the workers' scratch space is a new 0700 folder of the sweep's own: the planted
    folder is never entered and the victim keeps its content."""
    import os
    for n in ("CSource.fmu", "CGain.fmu"):
        (tmp_path / n).write_bytes((fmu_dir / n).read_bytes())
    (tmp_path / "s.toml").write_text(SCENARIO)
    tmp = tmp_path / "tmp"
    planted = tmp / "dask-scratch-space"
    planted.mkdir(parents=True)
    os.chmod(planted, 0o1777)
    victim = tmp_path / "victim"
    victim.write_text("keep me")
    for i in range(8):
        (planted / f"worker-{i}.dirlock").symlink_to(victim)
    (planted / "global.lock").symlink_to(victim)
    monkeypatch.setenv("TMPDIR", str(tmp))
    monkeypatch.setattr(tempfile, "tempdir", str(tmp))
    res = sw.sweep(tmp_path / "s.toml", {"g.k": "1:2:1"}, out=tmp_path / "out", dask=2, progress=False)
    assert (res.ran, res.failed) == (2, 0)
    assert victim.read_text() == "keep me"
    assert sorted(p.name for p in planted.iterdir()) == ["global.lock"] + [f"worker-{i}.dirlock" for i in range(8)]


def test_dask_sweep_leaves_no_port_and_no_extraction(tmp_path, fmu_dir, monkeypatch):
    for n in ("CSource.fmu", "CGain.fmu"):
        (tmp_path / n).write_bytes((fmu_dir / n).read_bytes())
    (tmp_path / "s.toml").write_text(SCENARIO)
    from armcosim.master.ssp_export import export_ssp
    ssp = export_ssp(tmp_path / "s.toml", tmp_path / "s.ssp")
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    monkeypatch.setenv("TMPDIR", str(tmp))           # the workers' temp folder
    monkeypatch.setattr(tempfile, "tempdir", str(tmp))
    before = set(listening())
    res = sw.sweep(ssp, {"g.k": "1:4:1"}, out=tmp_path / "out", dask=2, progress=False)
    assert (res.ran, res.failed) == (4, 0)
    assert set(res.column("t_end")) == {0.1} and sorted(res.column("g.k")) == [1, 2, 3, 4]
    assert set(listening()) <= before
    # the workers' extraction folders are gone with them; this process keeps its one copy
    # of the SSP until it exits (tested with SIGTERM in test_untrusted_archives)
    ours = [p.name for p in tmp.iterdir() if p.name.startswith("armcosim")]
    assert len(ours) == 1 and ours[0].startswith("armcosim-ssp-"), ours
    # dask's scratch folder was a private one of this sweep's (issue 26), removed with the cluster
    assert not (tmp / "dask-scratch-space").exists()
