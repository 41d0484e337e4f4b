"""The README and docs/ point only at what ships (issue 12, §6): every relative link of README.md
and docs/*.md names a file of the repository (and, with an anchor into a Markdown page, one of
its headings), and every Markdown page they mention by name exists."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]

#: [text](target) and ![alt](target), the target up to a space or the closing parenthesis
LINK = re.compile(r"!?\[[^\]]*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
#: a Markdown page named in the text (`docs/x.md`, charts.md, ../y.md), links or not
PAGE_NAME = re.compile(r"(?<![\w/.-])((?:\.\.?/)*[\w.-]+(?:/[\w.-]+)*\.md)\b")


def _slug(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, punctuation dropped (letters, digits, ``_``,
    ``-`` and spaces kept), spaces to hyphens."""
    text = re.sub(r"`|\*\*|\[|\]\([^)]*\)", "", heading.strip().lower())
    return re.sub(r"[^\w\- ]", "", text).replace(" ", "-")


def _anchors(page: Path) -> set:
    text = re.sub(r"```.*?```", "", page.read_text(encoding="utf-8"), flags=re.S)
    return {_slug(m.group(1)) for m in re.finditer(r"^#{1,6}\s+(.+?)\s*#*\s*$", text, re.M)}


def _targets(page: Path) -> list[str]:
    text = page.read_text(encoding="utf-8")
    return [m.group(1) for m in LINK.finditer(text)]


def _broken(page: Path, root: Path = ROOT) -> list[str]:
    """The relative links of ``page`` that name no file under ``root`` (or no heading of it)."""
    root = root.resolve()
    bad = []
    for target in _targets(page):
        if re.match(r"^[a-z][a-z0-9+.-]*:", target, re.I):
            continue  # an absolute URL (https:, mailto:): not a file of the repository
        path, _, anchor = target.partition("#")
        dest = (page.parent / path).resolve() if path else page.resolve()
        if not dest.exists() or root not in (dest, *dest.parents):
            bad.append(f"{target} (no such file in the repository)")
        elif anchor and dest.suffix == ".md" and anchor not in _anchors(dest):
            bad.append(f"{target} (no heading #{anchor} in {dest.relative_to(root)})")
    return bad


def _missing_pages(page: Path, root: Path = ROOT) -> list[str]:
    """The Markdown pages named in ``page``'s text (a link or not) that are no file under
    ``root``, relative to the page or to the root."""
    root = root.resolve()

    def found(name):
        return any((base / name).resolve().is_file() and root in (base / name).resolve().parents
                   for base in (page.parent, root))

    return sorted({name for name in PAGE_NAME.findall(page.read_text(encoding="utf-8")) if not found(name)})


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.relative_to(ROOT).as_posix())
def test_every_relative_link_points_into_the_repository(page):
    if page.name == "README.md":
        assert _targets(page), "the README links nothing"
    assert not _broken(page), f"{page.relative_to(ROOT)}: broken links {_broken(page)}"


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.relative_to(ROOT).as_posix())
def test_every_markdown_page_named_exists(page):
    """A page named in the text (such as a design note kept outside the repository) ships."""
    missing = _missing_pages(page)
    assert not missing, f"{page.relative_to(ROOT)} names pages the repository does not hold: {missing}"


def test_the_checks_see_a_broken_link_and_a_missing_page(tmp_path):
    docs = tmp_path / "repo" / "docs"
    docs.mkdir(parents=True)
    (docs / "a.md").write_text("# A page\n\n## The sign of `joint_wrench`\n")
    (tmp_path / "elsewhere.md").write_text("# outside the repository\n")
    page = tmp_path / "repo" / "README.md"
    page.write_text("[ok](docs/a.md) [ok](docs/a.md#the-sign-of-joint_wrench) [web](https://example.org/x.md)\n"
                    "[gone](docs/b.md) [bad anchor](docs/a.md#nothing) [outside](../elsewhere.md)\n"
                    "see DESIGN.md, docs/a.md and ../elsewhere.md\n")
    broken = _broken(page, tmp_path / "repo")
    assert [b.split(" ")[0] for b in broken] == ["docs/b.md", "docs/a.md#nothing", "../elsewhere.md"]
    assert _missing_pages(page, tmp_path / "repo") == ["../elsewhere.md", "DESIGN.md", "docs/b.md"]
