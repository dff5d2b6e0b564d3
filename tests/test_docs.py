"""The documentation (mkdocs.yml, docs/): the site builds with ``mkdocs build --strict`` (a
broken link, a missing anchor, an API reference griffe cannot resolve or a page left out of the
nav fails it), every page is in the nav, README's links into docs/ resolve, README and the
site's home page give the same Quick start, and the commands the pages show exist: every
``georotor`` subcommand and option is the command line's, every script and module is there."""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"
PAGES = sorted(p for p in DOCS.rglob("*.md") if "_hooks" not in p.parts)
LINK = re.compile(r"\]\(([^)\s]+)\)")
FENCE = re.compile(r"^```(\w*)\n(.*?)^```", re.S | re.M)


def nav_pages(nav: list) -> list[str]:
    """The page paths of mkdocs.yml's nav, at any depth."""
    out = []
    for item in nav:
        value = next(iter(item.values())) if isinstance(item, dict) else item
        out += nav_pages(value) if isinstance(value, list) else [value]
    return out


def heading_anchors(text: str) -> set[str]:
    """The anchors mkdocs (Python-Markdown's toc) gives the headings outside code blocks."""
    toc = pytest.importorskip("markdown.extensions.toc", reason="Markdown comes with mkdocs")
    slugify = toc.slugify

    text = FENCE.sub("", text)
    return {slugify(m.group(1).strip(), "-") for m in re.finditer(r"^#+ (.*)$", text, re.M)}


def test_the_site_builds_strictly(tmp_path: Path) -> None:
    pytest.importorskip("mkdocs", reason="the docs need the test or docs extra")
    site = tmp_path / "site"
    env = {**os.environ, "NO_MKDOCS_2_WARNING": "1"}  # mkdocs-material's banner, not a warning
    res = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "--config-file",
                          str(ROOT / "mkdocs.yml"), "--site-dir", str(site)], cwd=ROOT, env=env,
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stdout + res.stderr
    for page in PAGES:
        rel = page.relative_to(DOCS).with_suffix("")  # docs/a/b.md -> site/a/b/index.html
        html = site / (rel.parent if rel.name == "index" else rel) / "index.html"
        assert html.is_file(), html
    for picture in DOCS.glob("*.png"):
        assert (site / picture.name).is_file(), picture
    api = (site / "api" / "core" / "index.html").read_text(encoding="utf-8")
    assert "georotor.core.tableaus" in api and "Composition" in api  # the docstrings are in
    roles = [p for p in site.rglob("*.html") if ":func:<code>" in p.read_text(encoding="utf-8")]
    assert not roles, roles  # docs/_hooks/roles.py shows Sphinx roles as code


def test_every_page_is_in_the_nav() -> None:
    yaml = pytest.importorskip("yaml", reason="PyYAML comes with mkdocs")
    config = yaml.safe_load((ROOT / "mkdocs.yml").read_text(encoding="utf-8"))
    nav = nav_pages(config["nav"])
    assert len(nav) == len(set(nav)), nav
    assert sorted(nav) == sorted(str(p.relative_to(DOCS)) for p in PAGES)


def test_readme_links_resolve() -> None:
    """Every relative link of README.md names a file, and an anchor one of its headings."""
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    links = [t for t in LINK.findall(readme) if not re.match(r"[a-z]+:", t)]
    assert sum(t.startswith("docs/") for t in links) >= 15, links
    for target in links:
        path, _, anchor = target.partition("#")
        page = ROOT / path if path else ROOT / "README.md"
        assert page.exists(), target
        if anchor:
            assert anchor in heading_anchors(page.read_text(encoding="utf-8")), target
    linked = {t.partition("#")[0] for t in links}
    for page in ("docs/index.md", "docs/reliability.md", "docs/cli.md", "docs/hosts.md",
                 "docs/tutorials/maintainer.md"):
        assert page in linked, page


def quick_start(text: str) -> str:
    section = text.split("## Quick start", 1)[1]
    return FENCE.search(section).group(2)


def test_the_quick_start_is_the_same_in_readme_and_docs() -> None:
    readme = quick_start((ROOT / "README.md").read_text(encoding="utf-8"))
    assert readme == ("pip install -e . && python build_fmu.py --demo\n"
                      "pip install -e '.[test]' && pytest\n")
    assert quick_start((DOCS / "index.md").read_text(encoding="utf-8")) == readme


def shell_commands(text: str) -> list[list[str]]:
    """The commands of the ``sh`` code blocks, continuation lines joined, split on ``&&``."""
    out = []
    for lang, body in FENCE.findall(text):
        if lang != "sh":
            continue
        for line in body.replace("\\\n", " ").splitlines():
            for part in line.split("&&"):
                if part.strip():
                    out.append(shlex.split(part))
    return out


def test_the_commands_in_the_docs_exist() -> None:
    """Every ``georotor SUB --option`` of a shell block is a subcommand and an option of the
    command line (georotor.cli), every ``python FILE`` a file, every ``python -m MODULE`` a
    module: the tutorials' commands were run when they were written, this keeps them true."""
    import importlib.util

    from georotor.cli import _parsers

    _, parsers = _parsers()
    seen = set()
    for page in [ROOT / "README.md", *PAGES]:
        for argv in shell_commands(page.read_text(encoding="utf-8")):
            where = f"{page.relative_to(ROOT)}: {' '.join(argv)}"
            if argv[0] == "georotor":
                assert argv[1] in parsers, where
                options = parsers[argv[1]]._option_string_actions
                for word in argv[2:]:
                    if word.startswith("--"):
                        assert word.split("=")[0] in options, f"{where}: {word}"
                seen.add(argv[1])
            elif argv[0] == "python" and argv[1] == "-m":
                assert importlib.util.find_spec(argv[2]) is not None, where
            elif argv[0] == "python":
                assert (ROOT / argv[1]).is_file(), where
    assert {"build-fmu", "campbell", "unbalance", "export-ross", "sweep"} <= seen, seen
