"""The README is a front door and every link of the docs leads somewhere."""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md")), ROOT / "deploy" / "README.md"]
LINK = re.compile(r"\[[^\]]*\]\(([^)\s]+)\)")


def slug(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, punctuation dropped, spaces as hyphens."""
    text = re.sub(r"[`*_]", "", heading.strip().lower())
    return re.sub(r"\s", "-", re.sub(r"[^\w\s-]", "", text))


def anchors(page: Path) -> set[str]:
    return {slug(m.group(1)) for m in re.finditer(r"^#+\s+(.*)$", page.read_text(), re.M)}


def test_every_relative_link_and_anchor_exists():
    broken = []
    for page in PAGES:
        for target in LINK.findall(page.read_text()):
            if re.match(r"[a-z]+:", target):
                continue  # http(s), mailto: not this repository's
            path, _, anchor = target.partition("#")
            dest = (page.parent / path).resolve() if path else page
            if not dest.exists():
                broken.append(f"{page.relative_to(ROOT)}: {target} (no such file)")
            elif anchor and dest.suffix == ".md" and anchor not in anchors(dest):
                broken.append(f"{page.relative_to(ROOT)}: {target} (no such heading)")
    assert broken == []


def test_the_readme_is_a_front_door_and_reaches_every_page():
    text = (ROOT / "README.md").read_text()
    assert len(text.splitlines()) <= 200
    linked = {Path(t.partition("#")[0]).name for t in LINK.findall(text)}
    pages = {p.name for p in (ROOT / "docs").glob("*.md")}
    assert pages <= linked, sorted(pages - linked)
    # the two commands a fresh machine needs
    assert "pip install -e '.[plot]' && .venv/bin/rthshil loopback" in text
    assert "pip install -e '.[test,plot,browser,cluster,opensees]' && .venv/bin/python -m pytest -q" in text


def test_the_ci_runs_the_readmes_test_command():
    ci = (ROOT / ".ci" / "run").read_text()
    assert "pip install --quiet -e '.[test,plot,browser,cluster,opensees]'" in ci and "-m pytest -q" in ci


def test_every_subcommand_has_its_section_in_commands_md():
    from rthshil.cli import build_parser

    names = re.search(r"\{([a-z,-]+)\}", build_parser().format_usage()).group(1).split(",")
    text = (ROOT / "docs" / "commands.md").read_text()
    missing = [name for name in names if f"## `rthshil {name}`" not in text]
    assert missing == [] and "## `rsi-emulator`" in text and "## `ftsensor probe`" in text
