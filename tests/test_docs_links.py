"""Every relative link in README.md and docs/ resolves: to a file (or folder) of the repository,
and to one of its headings where a ``#fragment`` is given (GitHub's heading slugs)."""

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent

FENCE = re.compile(r"^(```|~~~).*?^\1", flags=re.S | re.M)
INLINE_CODE = re.compile(r"`[^`\n]*`")
INLINE_LINK = re.compile(
    r"!?\[(?:[^\[\]]|\[[^\[\]]*\])*\]"  # [text], one level of [] inside
    r"\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)"
)  # (target "title")
REFERENCE = re.compile(r"^\s{0,3}\[[^\]]+\]:\s*<?(\S+?)>?(?:\s+\"[^\"]*\")?\s*$", flags=re.M)
HEADING = re.compile(r"^\s{0,3}(#{1,6})\s+(.*?)\s*#*\s*$", flags=re.M)
EXTERNAL = re.compile(r"^[a-z][a-z0-9+.-]*:", flags=re.I)  # http:, https:, mailto:, ...


def documents(root=ROOT):
    """README.md and every Markdown file under docs/, recursively."""
    return [root / "README.md", *sorted((root / "docs").rglob("*.md"))]


def _prose(text):
    """The text without its fenced code blocks and inline code (links there are not links)."""
    return INLINE_CODE.sub("", FENCE.sub("", text))


def slug(heading):
    """GitHub's anchor of a heading: its rendered text lower-cased, characters other than
    letters, digits, '_', '-' and spaces dropped, spaces turned into '-'."""
    text = re.sub(r"!?\[([^\]]*)\]\([^)]*\)", r"\1", heading)  # a link: its text
    text = re.sub(r"<[^>]+>", "", text).replace("`", "").replace("*", "")
    return re.sub(r"[^\w\- ]", "", text.strip().lower()).replace(" ", "-")


def anchors(path):
    """The anchors of a Markdown file's headings, a repeated heading suffixed -1, -2, ..."""
    seen, out = {}, set()
    for _, title in HEADING.findall(FENCE.sub("", path.read_text())):
        base = slug(title)
        n = seen.get(base, 0)
        seen[base] = n + 1
        out.add(base if n == 0 else f"{base}-{n}")
    return out


def broken_links(path, root=ROOT):
    """``(target, reason)`` of each relative link of ``path`` that does not resolve."""
    prose = _prose(path.read_text())
    broken = []
    for target in INLINE_LINK.findall(prose) + REFERENCE.findall(prose):
        if EXTERNAL.match(target):
            continue
        file_part, _, fragment = target.partition("#")
        resolved = (path.parent / file_part).resolve() if file_part else path
        if not resolved.exists():
            broken.append((target, "no such file"))
        elif root.resolve() not in resolved.parents and resolved != root.resolve():
            broken.append((target, "outside the repository"))
        elif fragment:
            if resolved.suffix != ".md" or resolved.is_dir():
                broken.append((target, "a fragment into a file that is not Markdown"))
            elif fragment not in anchors(resolved):
                broken.append((target, f"no heading #{fragment}"))
    return broken


@pytest.mark.parametrize("path", documents(), ids=lambda p: p.relative_to(ROOT).as_posix())
def test_every_relative_link_resolves(path):
    assert broken_links(path) == []


def test_every_docs_page_is_reachable_from_the_readme():
    assert (ROOT / "docs" / "index.md") in documents()
    reached, todo = set(), [ROOT / "README.md"]
    while todo:
        page = todo.pop()
        if page in reached:
            continue
        reached.add(page)
        for target in INLINE_LINK.findall(_prose(page.read_text())):
            file_part = target.partition("#")[0]
            if file_part and not EXTERNAL.match(target) and file_part.endswith(".md"):
                todo.append((page.parent / file_part).resolve())
    assert sorted(set(documents()) - reached) == []


def test_slugs_follow_github():
    assert slug("Sign convention and units") == "sign-convention-and-units"
    assert slug("`x_F` from the window") == "x_f-from-the-window"
    assert slug("Stages I–IV, and the stop") == "stages-iiv-and-the-stop"
    assert slug("*The verdict* before stage II") == "the-verdict-before-stage-ii"


def test_the_checker_finds_a_missing_file_and_a_missing_heading(tmp_path):
    root = tmp_path / "repo"
    (root / "docs").mkdir(parents=True)
    (root / "docs" / "a.md").write_text("# Title\n\n## Same\n\n## Same\n")
    page = root / "README.md"
    page.write_text(
        "[ok](docs/a.md) [ok](docs/a.md#title) [ok](docs/a.md#same-1) [ok](#here)\n"
        "# Here\n[web](https://example.org/x.md) `[code](nowhere.md)`\n"
        "```\n[fenced](nowhere.md)\n```\n"
        "[gone](docs/b.md) [no heading](docs/a.md#same-2) ![img](fig.png)\n"
        "[outside](../x.md)\n[ref]: docs/c.md\n"
    )
    (tmp_path / "x.md").write_text("")
    assert broken_links(page, root=root) == [
        ("docs/b.md", "no such file"),
        ("docs/a.md#same-2", "no heading #same-2"),
        ("fig.png", "no such file"),
        ("../x.md", "outside the repository"),
        ("docs/c.md", "no such file"),
    ]
