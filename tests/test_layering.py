"""The architecture's rules, checked on the source: no import cycles, a core free of I/O, __all__."""

import ast
import importlib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("rthshil", "rsi_emulator", "ftsensor")
# The pure, synchronous core: no sockets, clocks of the I/O kind, asyncio or CAN.
CORE = ("scenario", "config", "substructure", "integrators", "specimen", "reference", "ilc", "npc", "hybrid",
        "transfer", "actuators", "plant", "trials", "record", "virtual", "robot_arm", "stewart", "overrides",
        "stats")
IO = {"asyncio", "socket", "can", "selectors", "threading"}


def _modules():
    for pkg in PACKAGES:
        for path in sorted((ROOT / pkg).rglob("*.py")):
            parts = path.relative_to(ROOT).with_suffix("").parts
            name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
            yield name, path


def _imports(name: str, path: Path) -> set[str]:
    """Every module ``name`` imports, at module level or inside a function (a lazy import is still an edge)."""
    tree = ast.parse(path.read_text())
    is_pkg = path.name == "__init__.py"
    base = name.split(".") if is_pkg else name.split(".")[:-1]
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                mod = ".".join(base[: len(base) - node.level + 1] + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            out.add(mod)
            out.update(f"{mod}.{a.name}" for a in node.names)  # from pkg import module
    return out


def _graph():
    mods = dict(_modules())
    return {m: {i for i in _imports(m, p) if i in mods and i != m} for m, p in mods.items()}


def test_there_are_no_import_cycles():
    graph = _graph()
    # a package's __init__ re-exporting its own modules is not a cycle of the code
    graph = {m: {i for i in deps if not m.startswith(i + ".")} for m, deps in graph.items()}
    state: dict[str, int] = {}
    cycles = []

    def visit(m, stack):
        state[m] = 1
        for d in sorted(graph[m]):
            if state.get(d) == 1:
                cycles.append(stack[stack.index(d):] + [d])
            elif d not in state:
                visit(d, stack + [d])
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m, [m])
    assert not cycles, cycles


def test_the_core_does_no_io():
    for name in CORE:
        path = ROOT / "rthshil" / f"{name}.py"
        top = {i.split(".")[0] for i in _imports(f"rthshil.{name}", path)}
        assert not top & IO, (name, top & IO)


@pytest.mark.parametrize("package", ["rthshil", "rthshil.rsi", "rsi_emulator", "ftsensor"])
def test_each_package_declares_and_exports_its_public_api(package):
    mod = importlib.import_module(package)
    assert mod.__all__, package
    for name in mod.__all__:
        assert getattr(mod, name) is not None, (package, name)


def test_the_command_line_starts_without_loading_scipy():
    """``rthshil --help`` and the choice of a subcommand load no SciPy: scipy.sparse, .integrate,
    .linalg and .signal cost 1.3 s together and are loaded where a model or filter needs them."""
    import subprocess
    import sys

    code = ("import sys, rthshil.cli, rthshil.virtual, rthshil.substructure, rthshil.hybrid; "
            "print(sorted(m for m in sys.modules if m.startswith('scipy.')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT).stdout
    assert out.strip() == "[]", out
