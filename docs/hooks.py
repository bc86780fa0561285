"""MkDocs hook: the repository's own Markdown pages and figures, served at their repository paths.

``BENCHMARKS.md`` (written by ``benchmarks.run``), ``paper/RESULTS.md`` (written by ``paper.figures``),
``train/README.md`` and the other pages below live beside their code and are read there on GitHub; this hook adds
them to the site under the same paths, so each has one source and its relative links (figures, other pages) work
in both places. A mirrored page's link into ``docs/`` (right on GitHub) is rewritten to where that page is served
(the site's root is ``docs/``).
"""

from __future__ import annotations

import os
import re
from pathlib import Path, PurePosixPath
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


#: A Markdown link's target: ``](target)`` or ``](target#anchor)``.
_LINK = re.compile(r"\]\(([^)\s#]+)(#[^)\s]*)?\)")


def on_page_markdown(markdown: str, page: Any, config: Any, files: Files) -> str:
    """Rewrites a mirrored page's relative links into ``docs/`` to their site paths (MkDocs ``on_page_markdown``)."""
    if Path(page.file.src_dir).resolve() != ROOT:
        return markdown
    here = PurePosixPath(page.file.src_uri).parent

    def rewrite(match: re.Match[str]) -> str:
        target, anchor = match.group(1), match.group(2) or ""
        if "://" in target or target.startswith("/"):
            return match.group(0)
        parts = PurePosixPath(os.path.normpath(here / target)).parts
        if not parts or parts[0] != "docs":
            return match.group(0)
        served = os.path.relpath(PurePosixPath(*parts[1:]), here if str(here) != "." else ".")
        return f"]({PurePosixPath(served).as_posix()}{anchor})"

    return _LINK.sub(rewrite, markdown)
