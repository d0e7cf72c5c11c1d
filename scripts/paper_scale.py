"""Keep the paper-scale pipelines in step with the pipelines they scale.

Usage::

    .venv/bin/python scripts/paper_scale.py [--check]

``pipelines/paper-scale.toml`` is ``pipelines/paper.toml`` on a task of the paper's
scale: its own ``[normals]``, ``[stroke]``, ``[demo2]`` and ``[scenarios.*]`` tables (the
*scale tables*, each value naming its figure or section of the paper, or that it is not in
the paper) and its own opening comment; every other table is ``paper.toml``'s, text and
comments alike. ``pipelines/layup-paper-scale.toml`` is ``pipelines/layup.toml`` with the
same scale tables (copied from ``paper-scale.toml``, their one source) and its own opening
comment. This script rewrites what each file takes from elsewhere and keeps what is its
own, so a change of ``paper.toml`` or ``layup.toml`` (the plant, a switch) or of the scale
tables reaches both with one command. ``--check`` writes nothing and exits 1 when a file
is not in step (a test runs that).

The files are whole pipelines, not overlays: every stage and script reads them as any
other, and the ``pipeline_sha256`` their runs record covers everything they hold.
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PIPELINES = ROOT / "pipelines"
#: The source of the scale tables.
SOURCE = PIPELINES / "paper-scale.toml"
#: Each paper-scale pipeline and the pipeline it scales.
TARGETS = {
    PIPELINES / "paper-scale.toml": PIPELINES / "paper.toml",
    PIPELINES / "layup-paper-scale.toml": PIPELINES / "layup.toml",
}

#: The top-level tables a paper-scale pipeline holds of its own.
SCALE_TABLES = ("normals", "stroke", "demo2", "scenarios")

_HEADER = re.compile(r"^\s*\[\[?\s*([A-Za-z0-9_.\-\"]+?)\s*\]\]?\s*(#.*)?$")


def blocks(text: str) -> tuple[list[str], list[tuple[str, list[str]]]]:
    """Split a pipeline's text at its table headers.

    Returns
    -------
    preamble : list of str
        The lines before the first header (the opening comment).
    blocks : list of (str, list of str)
        Each table's top-level name and its lines, from its header to the next one.
    """
    preamble: list[str] = []
    out: list[tuple[str, list[str]]] = []
    for line in text.splitlines(keepends=True):
        m = _HEADER.match(line)
        if m:
            out.append((m.group(1).split(".")[0].strip('"'), [line]))
        elif out:
            out[-1][1].append(line)
        else:
            preamble.append(line)
    return preamble, out


def _without_trailing_blanks(lines: list[str]) -> list[str]:
    end = len(lines)
    while end > 0 and not lines[end - 1].strip():
        end -= 1
    return lines[:end]


def synced(base_text: str, scale_text: str, preamble_text: str | None = None) -> str:
    """``base_text`` with its scale tables replaced by those of ``scale_text``.

    The scale tables stand where ``base_text`` has its own tables of the same name (in
    their order within the file); the opening comment is ``preamble_text``'s (default
    ``scale_text``'s).

    Raises
    ------
    ValueError
        A scale table that ``base_text`` does not have, or one ``scale_text`` lacks.
    """
    pre, scale_blocks = blocks(scale_text if preamble_text is None else preamble_text)
    if preamble_text is not None:
        _, scale_blocks = blocks(scale_text)
    _, base_blocks = blocks(base_text)
    own: dict[str, list[str]] = {}
    for name, lines in scale_blocks:
        if name in SCALE_TABLES:
            own.setdefault(name, []).extend(lines)
    base_names = {name for name, _ in base_blocks}
    for name in SCALE_TABLES:
        if name not in own:
            raise ValueError(f"the paper-scale file has no [{name}] table")
        if name not in base_names:
            raise ValueError(f"the scaled pipeline has no [{name}] table to stand in for")
    out = list(pre)
    done: set[str] = set()
    for i, (name, lines) in enumerate(base_blocks):
        if name not in SCALE_TABLES:
            out.extend(lines)
            continue
        if name not in done:
            out.extend(_without_trailing_blanks(own[name]))
            done.add(name)
        if i + 1 == len(base_blocks) or base_blocks[i + 1][0] != name:
            # the blank lines that close the base's run of this table
            out.extend(lines[len(_without_trailing_blanks(lines)) :])
    return "".join(out)


def wanted() -> dict[Path, str]:
    """What each target should hold, from the files as they are now."""
    source = SOURCE.read_text()
    return {
        target: synced(base.read_text(), source, target.read_text())
        for target, base in TARGETS.items()
    }


def main(argv: list[str] | None = None) -> int:
    """Rewrite (or with ``--check`` only compare) the paper-scale pipelines."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="exit 1 if a file is not in step")
    args = ap.parse_args(argv)
    stale = []
    for target, text in wanted().items():
        if text == target.read_text():
            continue
        stale.append(target)
        if not args.check:
            tmp = target.with_suffix(".toml.tmp")
            tmp.write_text(text)
            tmp.replace(target)
            print(f"rewrote {target.relative_to(ROOT)}")
    if args.check and stale:
        names = ", ".join(str(t.relative_to(ROOT)) for t in stale)
        print(
            f"{names}: not in step with the pipelines they scale: run "
            ".venv/bin/python scripts/paper_scale.py",
            file=sys.stderr,
        )
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
