"""MkDocs hook: the repository's own Markdown pages and figures, served at their repository paths.

``BENCHMARKS.md`` (written by ``benchmarks.run``), ``paper/RESULTS.md`` (written by ``paper.figures``),
``train/README.md`` and the other pages below live beside their code and are read there on GitHub; this hook adds
them to the site under the same paths, so each has one source and its relative links (figures, other pages) work
in both places.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from mkdocs.structure.files import File, Files

ROOT = Path(__file__).resolve().parent.parent

#: Repository files added to the site as they are (globs relative to the repository root).
MIRRORED = (
    "BENCHMARKS.md",
    "benchmarks/*.md",
    "benchmarks/figures/*.png",
    "baselines/figures/*.png",
    "paper/RESULTS.md",
    "paper/figures/*.png",
    "train/README.md",
    "train/ppo_scratch/*.png",
    "train/agents/README.md",
)


def on_files(files: Files, config: Any) -> Files:
    """Adds the files of ``MIRRORED`` to the site (MkDocs event ``on_files``)."""
    for pattern in MIRRORED:
        for path in sorted(ROOT.glob(pattern)):
            files.append(
                File(
                    path.relative_to(ROOT).as_posix(),
                    src_dir=str(ROOT),
                    dest_dir=config["site_dir"],
                    use_directory_urls=config["use_directory_urls"],
                )
            )
    return files
