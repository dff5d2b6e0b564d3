"""mkdocs hook: the docstrings' Sphinx roles (:func:`name`, :mod:`.x`, ...) shown as code.

The docstrings are written for reading in the source and for Sphinx-style tools; mkdocstrings
renders them as Markdown (docstring_style: null), where a role would show as the literal
":func:" before the name."""

from __future__ import annotations

import re

ROLE = re.compile(r":(?:py:)?(?:mod|class|func|meth|attr|data|exc|obj|const):(?=<code>)")


def on_page_content(html: str, **kwargs: object) -> str:
    return ROLE.sub("", html)
