"""The user docs: docs/cli.md is the current help of ``tlfd``; every relative link of README.md,
CHANGELOG.md and docs/*.md points to a file (and heading) that exists; the README's commands parse."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

from execution import cli_docs

ROOT = Path(__file__).resolve().parents[2]
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")
FENCE = re.compile(r"^```.*?^```", re.MULTILINE | re.DOTALL)


def test_the_cli_page_is_the_current_help():
    text = cli_docs.PAGE.read_text(encoding="utf-8")
    if cli_docs.VERSION_LINE.format(cli_docs.PYTHON) not in text:
        pytest.skip(f"docs/cli.md was written with another Python than {cli_docs.PYTHON}")
    # In a process of its own: a test that registers an extra task must not change the help.
    result = subprocess.run([sys.executable, "-m", "execution.cli_docs", "--check"], cwd=ROOT,
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr


def test_the_check_names_a_stale_page(tmp_path, capsys):
    page = tmp_path / "cli.md"
    assert cli_docs.main(["--out", str(page)]) == 0
    assert cli_docs.main(["--out", str(page), "--check"]) == 0
    page.write_text(page.read_text(encoding="utf-8").replace("--episodes", "--runs", 1), encoding="utf-8")
    capsys.readouterr()
    assert cli_docs.main(["--out", str(page), "--check"]) == 1
    assert f"{page}: stale" in capsys.readouterr().err


def test_every_command_has_a_section():
    from execution.cli import build_parser

    page = cli_docs.cli_page()
    for parser in cli_docs.command_parsers(build_parser()):
        assert f"\n## {parser.prog}\n" in page


def _pages() -> list[Path]:
    return [ROOT / "README.md", ROOT / "CHANGELOG.md", *sorted((ROOT / "docs").glob("*.md"))]


def _anchors(page: Path) -> set[str]:
    """The anchors of a page's headings, as GitHub makes them (a repeated one gets -1, -2, ...)."""
    anchors: set[str] = set()
    for heading in re.findall(r"^#+ (.+)$", FENCE.sub("", page.read_text(encoding="utf-8")), re.MULTILINE):
        slug = re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")
        anchor, n = slug, 0
        while anchor in anchors:
            n += 1
            anchor = f"{slug}-{n}"
        anchors.add(anchor)
    return anchors


@pytest.mark.parametrize("page", _pages(), ids=lambda p: str(p.relative_to(ROOT)))
def test_every_relative_link_points_to_a_file_and_heading(page):
    text = FENCE.sub("", page.read_text(encoding="utf-8"))
    broken = []
    for target in LINK.findall(text):
        if re.match(r"[a-z][a-z0-9+.-]*:", target):
            continue  # a web address
        path, _, anchor = target.partition("#")
        linked = page.parent / path if path else page
        if not linked.exists():
            broken.append(target)
        elif anchor and linked.suffix == ".md" and anchor not in _anchors(linked):
            broken.append(target)
    assert broken == [], f"{page.relative_to(ROOT)}: links to missing files or headings: {broken}"


def test_the_readmes_commands_parse():
    from execution.cli import build_parser

    parser = build_parser()
    blocks = re.findall(r"^```sh\n(.*?)^```", (ROOT / "README.md").read_text(encoding="utf-8"), re.M | re.S)
    commands = [line.split("#")[0].split() for block in blocks for line in block.splitlines()
                if line.startswith("tlfd ")]
    assert len(commands) >= 8
    for words in commands:
        try:
            parser.parse_args(words[1:])
        except SystemExit:
            pytest.fail(f"README.md: `{' '.join(words)}` does not parse")
