"""The architecture's rules, checked on the source (docs/architecture.md).

* The folders of ``rthshil`` are its layers; every folder is declared in :data:`LAYERS` with the
  layers it may import, and a layer imports no higher one (module level or inside a function:
  a lazy import is still an edge). ``rsi_emulator`` and ``ftsensor`` are layers of their own.
* The pure layers never import asyncio, socket, can, threading, selectors, subprocess or time.
* There is no import cycle between modules.
* No module reads another's private names (``from x import _name``, ``obj._name`` of an object
  that is not ``self``).
* Each package declares its public API (``__all__``), and the command line starts without SciPy.

Each rule is a function of a source tree, so a test can plant a violation in a copy and see
the rule catch it.
"""

import ast
import importlib
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = ("rthshil", "rsi_emulator", "ftsensor")
ALL = {"base", "model", "control", "transfer", "protocol", "studies", "analysis", "rsi", "lab", "site", "monitor", "bench",
       "cli", "rsi_emulator", "ftsensor"}
# each layer: the layers it may import besides itself (lowest first)
LAYERS: dict[str, set[str]] = {
    "base": set(),
    "model": {"base"},
    "control": {"base", "model"},
    "transfer": {"base", "model"},
    "protocol": {"base", "model"},
    "analysis": {"base"},
    "studies": {"base", "model", "control", "transfer"},
    "rsi": {"base", "model", "control", "transfer", "protocol", "ftsensor"},  # the sensor's driver
    "lab": {"base", "model", "control", "transfer", "protocol", "studies", "rsi", "rsi_emulator", "ftsensor"},
    "site": {"base", "model", "control", "transfer", "protocol", "rsi", "lab"},  # OpenSees' site, a lab behind it
    "monitor": {"base", "model", "control", "protocol", "rsi"},
    "bench": ALL - {"bench", "cli"},
    "cli": ALL - {"cli"},
    "rsi_emulator": {"base", "model", "transfer", "protocol", "ftsensor"},
    "ftsensor": set(),
    "rthshil": ALL,  # the package's own __init__ (its public names) and __main__
}
PURE = ("base", "model", "control", "transfer", "protocol")
IO = {"asyncio", "socket", "can", "threading", "selectors", "subprocess", "time"}


def modules(root: Path, packages: tuple[str, ...] = PACKAGES) -> dict[str, Path]:
    out = {}
    for pkg in packages:
        for path in sorted((root / pkg).rglob("*.py")):
            parts = path.relative_to(root).with_suffix("").parts
            out[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return out


def imports(name: str, path: Path) -> list[tuple[str, list[str]]]:
    """``(module, names)`` of every import in ``name``, at any depth."""
    tree = ast.parse(path.read_text())
    base = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(a.name, []) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            mod = (".".join(base[: len(base) - node.level + 1] + ([node.module] if node.module else []))
                   if node.level else node.module or "")
            out.append((mod, [a.name for a in node.names]))
    return out


def layer(module: str) -> str:
    parts = module.split(".")
    if parts[0] != "rthshil":
        return parts[0]
    return parts[1] if len(parts) > 2 or (len(parts) == 2 and parts[1] in ALL) else "rthshil"


def graph(root: Path) -> dict[str, set[str]]:
    """Module -> the project's modules it imports (``from pkg import module`` counts as the module)."""
    mods = modules(root)
    g = {}
    for m, p in mods.items():
        deps = set()
        for mod, names in imports(m, p):
            if mod in mods:
                deps.add(mod)
            deps.update(f"{mod}.{n}" for n in names if f"{mod}.{n}" in mods)
        g[m] = deps - {m}
    return g


def layer_violations(root: Path) -> list[str]:
    out = []
    folders = {p.name for p in (root / "rthshil").iterdir() if (p / "__init__.py").exists()}
    out += [f"rthshil/{f}/ is a folder no layer rule names (add it to LAYERS)" for f in sorted(folders - set(LAYERS))]
    for m, deps in graph(root).items():
        here = layer(m)
        for d in sorted(deps):
            there = layer(d)
            if there != here and there not in LAYERS.get(here, set()):
                out.append(f"{m} ({here}) imports {d} ({there})")
    return out


def io_violations(root: Path) -> list[str]:
    out = []
    for m, p in modules(root).items():
        if layer(m) in PURE:
            top = {mod.split(".")[0] for mod, _ in imports(m, p)}
            out += [f"{m} imports {x}" for x in sorted(top & IO)]
    return out


def cycles(root: Path) -> list[list[str]]:
    # a package's __init__ re-exporting its own modules lazily is not a cycle of the code
    g = {m: {d for d in deps if not m.startswith(d + ".") and not d.startswith(m + ".")}
         for m, deps in graph(root).items()}
    state: dict[str, int] = {}
    found = []

    def visit(m, stack):
        state[m] = 1
        for d in sorted(g[m]):
            if state.get(d) == 1:
                found.append(stack[stack.index(d):] + [d])
            elif d not in state:
                visit(d, stack + [d])
        state[m] = 2

    for m in sorted(g):
        if m not in state:
            visit(m, [m])
    return found


def private_reads(root: Path, packages: tuple[str, ...] = PACKAGES) -> list[str]:
    """Private names of the project's modules read from elsewhere (a third-party module's own
    naming, lxml's ``etree._Element``, is not the project's to change)."""
    mods = modules(root, PACKAGES + ("tests",))
    out = []
    for m, p in modules(root, packages).items():
        tree = ast.parse(p.read_text())
        foreign = set()  # names bound to third-party modules
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                foreign |= {(a.asname or a.name).split(".")[0] for a in node.names if a.name.split(".")[0] not in PACKAGES}
            elif isinstance(node, ast.ImportFrom) and not node.level and (node.module or "").split(".")[0] not in PACKAGES:
                foreign |= {a.asname or a.name for a in node.names}
        for mod, names in imports(m, p):
            if mod in mods and mod != m:
                out += [f"{m} imports {mod}.{n}" for n in names if n.startswith("_") and not n.startswith("__")]
        for node in ast.walk(tree):
            if (isinstance(node, ast.Attribute) and node.attr.startswith("_") and not node.attr.startswith("__")
                    and not (isinstance(node.value, ast.Name) and node.value.id in ({"self", "cls"} | foreign))):
                out.append(f"{m}:{node.lineno} reads .{node.attr}")
    return out


def test_each_layer_imports_only_the_layers_below_it():
    assert layer_violations(ROOT) == []


def test_the_pure_layers_do_no_io():
    assert io_violations(ROOT) == []


def test_there_are_no_import_cycles():
    assert cycles(ROOT) == []


def test_no_module_reads_another_modules_private_names():
    assert private_reads(ROOT) == []


def test_the_tests_read_no_private_names_either():
    """A test holds what the code promises, not how it keeps it."""
    assert private_reads(ROOT, ("tests",)) == []


@pytest.fixture()
def planted(tmp_path):
    """A copy of the source tree to plant violations in."""
    for pkg in PACKAGES:
        shutil.copytree(ROOT / pkg, tmp_path / pkg, ignore=shutil.ignore_patterns("__pycache__", "static", "*.urdf"))
    return tmp_path


def _plant(root: Path, module: str, line: str) -> None:
    path = root / module
    path.write_text(path.read_text() + "\n\ndef _planted():\n    " + line + "\n")


def test_the_rules_catch_planted_violations(planted):
    assert layer_violations(planted) == [] and io_violations(planted) == [] and cycles(planted) == []
    _plant(planted, "rthshil/model/scenario.py", "from ..studies import virtual")  # upwards
    _plant(planted, "rthshil/control/npc.py", "import asyncio")  # I/O in the core
    _plant(planted, "rthshil/control/ilc.py", "from .hybrid import HybridLoop")  # hybrid imports ilc: a cycle
    _plant(planted, "ftsensor/driver.py", "from rthshil.base import stats")  # ftsensor imports nothing of rthshil
    _plant(planted, "rthshil/studies/sweep.py", "from .grid import _on_cluster")  # a private name
    (planted / "rthshil" / "extra").mkdir()
    (planted / "rthshil" / "extra" / "__init__.py").write_text("")
    layers = layer_violations(planted)
    assert "rthshil.model.scenario (model) imports rthshil.studies.virtual (studies)" in layers
    assert "ftsensor.driver (ftsensor) imports rthshil.base.stats (base)" in layers
    assert "rthshil/extra/ is a folder no layer rule names (add it to LAYERS)" in layers
    assert "rthshil.control.npc imports asyncio" in io_violations(planted)
    assert any("rthshil.control.ilc" in c and "rthshil.control.hybrid" in c for c in cycles(planted))
    assert "rthshil.studies.sweep imports rthshil.studies.grid._on_cluster" in private_reads(planted)


@pytest.mark.parametrize("package", ["rthshil", "rthshil.rsi", "rsi_emulator", "ftsensor"])
def test_each_package_declares_and_exports_its_public_api(package):
    mod = importlib.import_module(package)
    assert mod.__all__, package
    for name in mod.__all__:
        assert getattr(mod, name) is not None, (package, name)


def test_import_rthshil_keeps_its_public_names():
    """The names a lab's scripts use (README) are still there, whatever folder they live in."""
    import rthshil

    kept = {"Scenario", "load_scenario", "at_command_period", "apply_overrides", "HybridLoop", "TrialRecord",
            "TrialDriver", "TrialResult", "Plant", "VerticalMotion", "CartesianMotion", "ForceHistory", "ACTUATORS",
            "make_actuator", "register", "reference_solution", "VirtualExperiment", "TransferSettings",
            "run_campaign", "run_loopback", "ForceSource", "COLUMNS", "RecordWriter", "read_record"}
    assert kept <= set(rthshil.__all__)


def test_the_command_line_starts_without_loading_scipy():
    """``rthshil --help`` and the choice of a subcommand load no SciPy: scipy.sparse, .integrate,
    .linalg and .signal cost 1.3 s together and are loaded where a model or filter needs them."""
    code = ("import sys, rthshil.cli, rthshil.studies.virtual, rthshil.model.substructure, rthshil.control.hybrid; "
            "print(sorted(m for m in sys.modules if m.startswith('scipy.')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT).stdout
    assert out.strip() == "[]", out
