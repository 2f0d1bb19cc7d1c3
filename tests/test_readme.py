"""The README's promises: its links resolve inside the repository, and its two commands exist."""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()


def test_every_link_resolves_inside_the_repository():
    targets = [t for t in re.findall(r"\]\(([^)#\s]+)", README) if "://" not in t]
    assert targets, "the README links to nothing"
    missing = [t for t in targets if not (ROOT / t).exists()]
    assert missing == []


def test_the_two_commands_are_scripts_of_the_repository():
    commands = re.findall(r"^bash (scripts/\S+)", README, flags=re.M)
    assert commands[:2] == ["scripts/quickstart.sh", "scripts/test.sh"]
    assert all((ROOT / c).is_file() for c in commands)
    assert "bash scripts/test.sh" in (ROOT / ".ci" / "run").read_text()
