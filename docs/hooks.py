"""MkDocs hook: the repository's own Markdown pages and figures, served at their repository paths.

``BENCHMARKS.md`` (written by ``benchmarks.run``), ``paper/RESULTS.md`` (written by ``paper.figures``),
``train/README.md`` and the other pages below live beside their code and are read there on GitHub; this hook adds
them to the site under the same paths, so each has one source and its relative links (figures, other pages) work
in both places. A mirrored page's link into ``docs/`` (right on GitHub) is rewritten to where that page is served
(the site's root is ``docs/``), and a ``docs/`` page's link out to a mirrored page (``../BENCHMARKS.md``, right on
GitHub) to where that page is served.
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


def _mirrored(path: PurePosixPath) -> bool:
    """Whether repository path ``path`` is one of the files that ``MIRRORED`` adds to the site."""
    return any(path.match(pattern) and len(path.parts) == len(PurePosixPath(pattern).parts) for pattern in MIRRORED)


def on_page_markdown(markdown: str, page: Any, config: Any, files: Files) -> str:
    """Rewrites relative links between ``docs/`` and the mirrored pages to their site paths (``on_page_markdown``).

    A mirrored page's link into ``docs/`` and a ``docs/`` page's link out to a mirrored file (``../train/README.md``,
    right on GitHub) both become the path where the target is served; other links are left to MkDocs.
    """
    mirrored_page = Path(page.file.src_dir).resolve() == ROOT
    here = PurePosixPath(page.file.src_uri).parent
    # The page's folder as a repository path.
    repo_here = here if mirrored_page else PurePosixPath("docs") / here

    def rewrite(match: re.Match[str]) -> str:
        target, anchor = match.group(1), match.group(2) or ""
        if "://" in target or target.startswith("/"):
            return match.group(0)
        repo_target = PurePosixPath(os.path.normpath(repo_here / target))
        parts = repo_target.parts
        if mirrored_page and parts and parts[0] == "docs":
            served = PurePosixPath(*parts[1:])
        elif not mirrored_page and parts and parts[0] != "docs" and _mirrored(repo_target):
            served = repo_target
        else:
            return match.group(0)
        relative = os.path.relpath(served, here if str(here) != "." else ".")
        return f"]({PurePosixPath(relative).as_posix()}{anchor})"

    return _LINK.sub(rewrite, markdown)
