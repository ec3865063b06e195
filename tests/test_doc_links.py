"""References into the performance pages resolve (docs/performance.md: today's profile and figures;
docs/history/performance-rounds.md: the rounds, verbatim). README, docs, code comments and tests
cite them as ``docs/X.md, "Heading"``, ``docs/X.md ("Heading"`` or ``docs/X.md, round N``; each
cited heading must begin a heading of that file. Seen failing on main 4515fb7 (wcnav/world/mjc.py
cited "The compiled substep loop", a heading performance.md never had) and on a planted README
reference to "Round 12"."""
from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).parents[1]
PAGES = ("docs/performance.md", "docs/history/performance-rounds.md")
# a path, then `, "Heading"` or ` ("Heading"`, or `, round N` / `, rounds N and M`; across line breaks
QUOTED = re.compile(r'(docs/[\w./-]+?\.md)`?(?:,\s*|\s*\()"([^"]+)"')
ROUNDS = re.compile(r"(docs/[\w./-]+?\.md)`?(?:,\s*|\s*\()rounds? (\d+)(?: and (\d+))?")
LINK = re.compile(r"\]\(([^)#\s]+\.md)(?:#[^)]*)?\)")


def sources(root: Path) -> list[Path]:
    return [root / "README.md", *sorted((root / "docs").rglob("*.md")), *sorted(root.glob("wcnav/**/*.py")),
            *sorted(root.glob("tests/**/*.py")), *sorted(root.glob("bench/*.py"))]


def headings(page: Path) -> list[str]:
    return [re.sub(r"\s+", " ", line.lstrip("#").strip()).lower()
            for line in page.read_text().splitlines() if line.startswith("#")]


def unresolved(root: Path) -> list[str]:
    """Each reference to one of PAGES that names a missing file or a heading the page lacks."""
    bad = []
    for f in sources(root):
        # a reference may run over a line break, a comment's ``#`` included
        text = re.sub(r"\s*\n\s*(?:#\s*)?", " ", f.read_text())
        where = f.relative_to(root)
        for m in QUOTED.finditer(text):
            if m.group(1) in PAGES:
                page, quoted = root / m.group(1), re.sub(r"\s+", " ", m.group(2)).lower()
                if not page.exists() or not any(h.startswith(quoted) for h in headings(page)):
                    bad.append(f'{where}: {m.group(1)}, "{m.group(2)}"')
        for m in ROUNDS.finditer(text):
            if m.group(1) in PAGES:
                page = root / m.group(1)
                for n in m.groups()[1:]:
                    if n and not (page.exists() and any(re.match(rf"round {n}\b", h) for h in headings(page))):
                        bad.append(f"{where}: {m.group(1)}, round {n}")
        for page in PAGES:
            if page in text and not (root / page).exists():
                bad.append(f"{where}: {page}")
    return bad


def test_references_into_the_performance_pages_resolve():
    assert unresolved(ROOT) == []


def test_the_performance_pages_links_resolve():
    """The pages' own relative links (performance.md to the history and back)."""
    for page in PAGES:
        p = ROOT / page
        links = LINK.findall(p.read_text())
        assert links, page
        for target in links:
            assert (p.parent / target).resolve().exists(), f"{page}: {target}"


def test_the_history_keeps_every_round():
    """The rounds moved out of performance.md are all in the history: rounds 2 to 11 and the
    2026-12-18 sections of the first."""
    hs = headings(ROOT / PAGES[1])
    for n in range(2, 12):
        assert any(re.match(rf"round {n}\b", h) for h in hs), n
    for first in ("the profile (`python -m bench --profile`), before and after, 2026-12-18",
                  "the figures, before and after (issue 27)"):
        assert first in hs
