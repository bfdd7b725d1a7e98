#!/usr/bin/env python3
"""The interface tables of ``docs/swap-a-block.md``, generated from the built FMUs' modelDescriptions.

Each block's table sits between ``<!-- interface MODEL -->`` and ``<!-- end interface MODEL -->``
and is exactly ``armcosim inspect MODEL.fmu --markdown`` (:func:`armcosim.cli.inspect.markdown_table`),
so it cannot drift from the FMUs: ``tests/fmu/test_swap_a_block.py`` regenerates it and compares.

Usage: ``python3 tools/docs_tables.py [--fmu-dir DIR] [--write]`` (default ``build/fmus``; without
``--write`` it checks, exit 1 and the blocks that differ when the doc is out of step).
"""
from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "swap-a-block.md"

#: The blocks the guide documents, by model name (the FMU file is MODEL.fmu).
BLOCKS = ("TwoLinkArm", "EllipseTrajectory", "AdaptiveComputedTorque", "PDComputedTorque", "CoopArmsPlant",
          "CoopTrajectory", "CoopAdaptiveController", "CoopRBFController")


def block_table(fmu: Path) -> str:
    """The Markdown table of one FMU's variables (``armcosim inspect FMU --markdown``)."""
    from armcosim.cli.inspect import markdown_table
    from armcosim.master.system import read_component_info

    problems: list[str] = []
    info = read_component_info(fmu.stem, fmu, problems=problems, where="")
    if info is None:
        raise SystemExit(f"docs_tables: {fmu}: {'; '.join(problems)}")
    return markdown_table(info)


def render_doc(text: str, fmu_dir: Path) -> str:
    """``text`` with every interface block replaced by the table of ``fmu_dir/MODEL.fmu``."""
    def table(m: re.Match) -> str:
        model = m.group(1)
        return f"<!-- interface {model} -->\n{block_table(Path(fmu_dir) / f'{model}.fmu')}\n<!-- end interface {model} -->"
    return re.sub(r"<!-- interface (\w+) -->\n.*?<!-- end interface \1 -->", table, text, flags=re.S)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fmu-dir", type=Path, default=ROOT / "build" / "fmus")
    ap.add_argument("--write", action="store_true", help="rewrite docs/swap-a-block.md")
    args = ap.parse_args(argv)
    text = DOC.read_text()
    new = render_doc(text, args.fmu_dir)
    if args.write:
        DOC.write_text(new)
        return 0
    if new != text:
        stale = [m for m in BLOCKS if f"<!-- interface {m} -->" in text and
                 text.split(f"<!-- interface {m} -->", 1)[1].split("<!-- end", 1)[0]
                 != new.split(f"<!-- interface {m} -->", 1)[1].split("<!-- end", 1)[0]]
        print(f"docs_tables: {DOC.relative_to(ROOT)} is out of step with the FMUs in {args.fmu_dir}: "
              f"{', '.join(stale)}; run python3 tools/docs_tables.py --write", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
