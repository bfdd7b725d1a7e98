"""What several benchmarks share: the FMUs to measure, the machine's load."""
from __future__ import annotations

import contextlib
import io
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def fmus_to_measure(fmu_dir: Path | None, tmp: str) -> Path:
    """``fmu_dir`` when given (prebuilt FMUs), else every FMU built from the current sources into
    ``tmp`` (``build_fmus.py``, without validation)."""
    if fmu_dir is not None:
        return fmu_dir
    sys.path.insert(0, str(ROOT))
    import build_fmus
    with contextlib.redirect_stdout(io.StringIO()):
        if build_fmus.main(["--out", str(tmp), "--quiet", "--no-validate"]) != 0:
            raise SystemExit("build_fmus.py failed")
    return Path(tmp)


def load_average() -> str:
    """The 1, 5 and 15 minute load averages, as /proc/loadavg gives them."""
    return " ".join(Path("/proc/loadavg").read_text().split()[:3])
