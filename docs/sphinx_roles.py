"""Griffe extension: the reStructuredText habits of the docstrings, as Markdown.

The docstrings are written for ``help()`` and for the site alike. A Sphinx role (``:class:`X```, ``:mod:`X```,
...) becomes an optional cross-reference of mkdocs-autorefs: a link where the object is documented on the site,
plain code where it is not; a name without a package (``:class:`World```) is looked up beside the object whose
docstring holds it. A paragraph ending in ``::`` (a literal block follows) ends in ``:``; the indented block after
it is already a Markdown code block.
"""

from __future__ import annotations

import re
from typing import Any

from griffe import Extension, Object

ROLE = re.compile(r":(?:class|mod|func|meth|attr|data|exc|obj):`(~?)([\w.]+)`")
LITERAL = re.compile(r"(?<=\S)::$", flags=re.MULTILINE)
PACKAGES = ("commaware", "baselines", "train")


def _target(obj: Object, name: str) -> str:
    if name.split(".", 1)[0] in PACKAGES:
        return name
    scope = obj if obj.is_class or obj.is_module else obj.parent
    if scope is not None and scope.is_class and "." in name:
        scope = scope.module  # Class.method, from inside another class
    return f"{scope.path}.{name}" if scope is not None else name


class SphinxRoles(Extension):
    """Rewrites the roles of every docstring when Griffe loads an object."""

    def on_instance(self, *, obj: Object, **kwargs: Any) -> None:
        if obj.docstring is None or ":" not in obj.docstring.value:  # neither a role nor a literal block
            return

        def link(match: re.Match[str]) -> str:
            short, name = match.groups()
            title = name.rsplit(".", 1)[-1] if short else name
            return f'<autoref identifier="{_target(obj, name)}" optional><code>{title}</code></autoref>'

        obj.docstring.value = LITERAL.sub(":", ROLE.sub(link, obj.docstring.value))
