"""The package reads as the data flows: each stage imports only from the stages before it."""

import ast
from pathlib import Path

import watchdemo

#: Stages in the order of the flow; a module may import from its own stage and the ones before.
STAGES = ("core", "record", "envs", "sim", "pose", "demos", "policies", "sweep", "live", "quickstart", "cli")
PACKAGE = Path(watchdemo.__file__).parent


def stage_of(module: str) -> str | None:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 and parts[0] == "watchdemo" and parts[1] in STAGES else None


def imported_modules(path: Path) -> set[str]:
    """Every ``watchdemo`` module a file imports, at the top or inside functions."""
    modules = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            modules.add(node.module)
        elif isinstance(node, ast.Import):
            modules.update(alias.name for alias in node.names)
    return {m for m in modules if m.startswith("watchdemo.")}


def test_every_module_belongs_to_a_stage():
    loose = [p.name for p in PACKAGE.glob("*.py") if p.stem not in (*STAGES, "__init__", "__main__")]
    assert loose == [], f"modules outside the stages: {loose}"


def test_no_stage_imports_a_later_one():
    against_the_flow = []
    for path in PACKAGE.rglob("*.py"):
        relative = path.relative_to(PACKAGE.parent).with_suffix("")
        own = stage_of(".".join(relative.parts)) or path.stem
        if own not in STAGES:
            continue
        for module in imported_modules(path):
            other = stage_of(module)
            if other is not None and STAGES.index(other) > STAGES.index(own):
                against_the_flow.append(f"{relative} imports {module}")
    assert against_the_flow == []


def test_the_check_sees_imports_inside_functions(tmp_path):
    probe = tmp_path / "probe.py"
    probe.write_text("def f():\n    from watchdemo.policies.train import train\n")
    assert imported_modules(probe) == {"watchdemo.policies.train"}
