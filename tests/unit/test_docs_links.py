"""README.md and docs/ link only inside the repository: every relative Markdown link
(and image) resolves to a file or folder in the checkout, and no doc points at a path
outside it (`../shared/...` exists on a developer's machine, not in a user's clone)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
DOCS = sorted([REPO / "README.md", *(REPO / "docs").rglob("*.md")])
# [text](target) and ![alt](target); the target ends at whitespace or ")".
LINK = re.compile(r"!?\[[^\]]*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
# A path written out (in backticks or not) that climbs out of its folder. Not after "=":
# a `$schema=../../schemas/...` line is relative to the YAML file that holds it.
CLIMB = re.compile(r"(?<![\w./=-])((?:\.\./)+[\w.-][^\s`'\")\]]*)")
EXTERNAL = ("http://", "https://", "mailto:")
# Written to escape on purpose: diagnostics.md's OR413 example (`openral plan --robot ../etc`).
HOSTILE_EXAMPLES = frozenset({"../etc"})


def relative_links(text: str) -> list[str]:
    return [t for t in LINK.findall(text) if not t.startswith((*EXTERNAL, "#"))]


def outside(doc: Path, target: str) -> bool:
    resolved = (doc.parent / target.split("#", 1)[0]).resolve()
    return not resolved.is_relative_to(REPO)


def dangling(doc: Path, written: str) -> bool:
    """A path written out in prose may be meant from the doc's folder or from the
    checkout's top (as commands are run); it must name something in the repository
    either way it is read."""
    for base in (doc.parent, REPO):
        path = (base / written.split("#", 1)[0]).resolve()
        if path.is_relative_to(REPO) and path.exists():
            return False
    return True


@pytest.mark.parametrize("doc", DOCS, ids=lambda p: p.relative_to(REPO).as_posix())
def test_every_relative_link_resolves_inside_the_repository(doc: Path) -> None:
    text = doc.read_text(encoding="utf-8")
    broken = []
    for target in relative_links(text):
        path = (doc.parent / target.split("#", 1)[0]).resolve()
        if outside(doc, target) or not path.exists():
            broken.append(target)
    assert broken == []


@pytest.mark.parametrize("doc", DOCS, ids=lambda p: p.relative_to(REPO).as_posix())
def test_no_path_in_a_doc_points_outside_the_repository(doc: Path) -> None:
    text = doc.read_text(encoding="utf-8")
    written = [t for t in CLIMB.findall(text) if t not in HOSTILE_EXAMPLES]
    assert [t for t in written if dangling(doc, t)] == []


def test_the_checks_can_fail() -> None:
    doc = REPO / "docs" / "x.md"  # judged from docs/, as the real pages are
    text = ("[ok](editor.md) [anchor](#top) [web](https://example.org) ![img](images/nope.png) "
            "[out](../../elsewhere.md) see `../shared/reference/upstream-robot-format.md`")
    links = relative_links(text)
    assert links == ["editor.md", "images/nope.png", "../../elsewhere.md"]
    assert [t for t in links if outside(doc, t)] == ["../../elsewhere.md"]
    assert not (doc.parent / "images/nope.png").exists()
    assert [t for t in CLIMB.findall(text) if dangling(doc, t)] == [
        "../../elsewhere.md", "../shared/reference/upstream-robot-format.md"]
    assert not dangling(doc, "../openral_cfg/cli.py")  # docs/../openral_cfg is the package
    assert CLIMB.findall("# yaml-language-server: $schema=../../schemas/x.json") == []


def test_readme_links_every_doc_page() -> None:
    readme = (REPO / "README.md").read_text(encoding="utf-8")
    linked = {t for t in relative_links(readme) if t.startswith("docs/") and t.endswith(".md")}
    assert {"docs/editor.md", "docs/ARCHITECTURE.md", "docs/diagnostics.md"} <= linked


def test_the_readme_set_up_has_exactly_the_two_commands_a_newcomer_copies() -> None:
    """One runs the main job, one runs the tests (the README command `.ci/run` ends with);
    every other command in the section is inline text, not a block to copy."""
    readme = (REPO / "README.md").read_text(encoding="utf-8")
    section = readme.split("## Set up", 1)[1].split("\n## ", 1)[0]
    blocks = re.findall(r"```bash\n(.*?)\n```", section, flags=re.S)
    assert len(blocks) == 2 and section.count("```") == 4, blocks
    main_job, tests = blocks
    assert "pip install -e ." in main_job and "openral run --robot panda_mobile" in main_job
    assert tests.endswith("pip install -e '.[test]' && MUJOCO_GL=egl pytest")
    ci = (REPO / ".ci" / "run").read_text(encoding="utf-8")
    assert "pip install -q -e '.[test]'" in ci and "\npytest\n" in ci
