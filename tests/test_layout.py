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


#: Writers allowed to write in place: the recorder streams into its session file (MCAP chunks,
#: recovered after a kill by `record/session_io.py`), and `plot_demos` draws at whatever path its
#: caller gives, which is an atomic partial.
WRITES_IN_PLACE = {("record/session_io.py", "__init__"), ("demos/dataset.py", "plot_demos")}


def writes_outside_core_files(path: Path, root: Path = PACKAGE) -> list[str]:
    """Calls that write a file (``write_text``, ``write_bytes``, ``savefig``, ``open`` for writing)
    at anything but an atomic partial path, as ``FILE:FUNCTION:LINE``."""
    source = path.read_text()
    found = []
    for function in ast.walk(ast.parse(source)):
        if not isinstance(function, (ast.FunctionDef, ast.AsyncFunctionDef)):
            continue
        for call in ast.walk(function):
            if not isinstance(call, ast.Call):
                continue
            func = call.func
            if isinstance(func, ast.Attribute) and func.attr in ("write_text", "write_bytes"):
                target = func.value
            elif isinstance(func, ast.Attribute) and func.attr == "savefig" and call.args:
                target = call.args[0]
            elif isinstance(func, ast.Name) and func.id == "open" and any(m in _open_mode(call) for m in "wax"):
                target = call.args[0]
            else:
                continue
            if "partial" not in ast.get_source_segment(source, target):
                found.append(f"{path.relative_to(root)}:{function.name}:{call.lineno}")
    return found


def _open_mode(call: ast.Call) -> str:
    mode = call.args[1] if len(call.args) > 1 else next((k.value for k in call.keywords if k.arg == "mode"), None)
    return mode.value if isinstance(mode, ast.Constant) else "r"


def test_every_output_is_written_whole_through_core_files():
    # A Ctrl-C at the wrong moment must not leave half a file (watchdemo/core/files.py).
    in_place = [w for p in PACKAGE.rglob("*.py") for w in writes_outside_core_files(p) if "core/files.py" not in w]
    assert [w for w in in_place if tuple(w.split(":")[:2]) not in WRITES_IN_PLACE] == []


def test_the_write_check_sees_a_file_written_in_place(tmp_path):
    probe = tmp_path / "probe.py"
    probe.write_text(
        "def f(out, partial):\n    out.write_text('x')\n    (partial / 'a').write_text('y')\n"
        "    open(out, mode='wb')\n    open(out)\n    fig.savefig(partial)\n"
    )
    assert writes_outside_core_files(probe, tmp_path) == ["probe.py:f:2", "probe.py:f:4"]
