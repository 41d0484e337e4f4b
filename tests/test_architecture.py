"""The house: the package's import graph has no circle and no arrow from a lower layer to a
higher one (docs/architecture.md names the layers), and the simulator's C reads its tables
only through the generated layout."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PKG = ROOT / "hbe_sym"

#: layer of each top-level module or subpackage; a module may import its own layer and below
LAYERS = {
    "_version": 0, "backend": 0, "_native": 0,
    "lie": 1,
    "body": 2,
    "derive": 3, "io": 3,
    "codegen": 4,
    "api": 5,
    "sim": 6, "control": 6, "viewer": 6,
    "injury": 7, "scenarios": 8, "population": 8, "equations": 8, "report": 8, "cli": 9, "__init__": 9,
}


#: the upward imports allowed, each lazy inside one method, with its reason
UPWARD = {
    ("hbe_sym.sim.result", "hbe_sym.report.figures"):
        "Result.plot, a notebook quick look, draws the report's own figures",
}


def _module_name(path: Path) -> str:
    rel = path.relative_to(ROOT).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _modules() -> dict:
    return {_module_name(p): p for p in PKG.rglob("*.py")}


def _resolve(mod: str, is_pkg: bool, node: ast.ImportFrom) -> str:
    base = mod.split(".") if is_pkg else mod.split(".")[:-1]
    if node.level:
        base = base[: len(base) - (node.level - 1)]
        return ".".join(base + ([node.module] if node.module else []))
    return node.module or ""


def _imports(mods: dict) -> dict:
    """module -> set of hbe_sym modules it imports (anywhere in the file, lazy imports too)."""
    out = {}
    for mod, path in mods.items():
        tree = ast.parse(path.read_text())
        is_pkg = path.name == "__init__.py"
        deps = set()
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                for a in node.names:
                    if a.name.startswith("hbe_sym"):
                        deps.add(a.name)
            elif isinstance(node, ast.ImportFrom):
                target = _resolve(mod, is_pkg, node)
                if not target.startswith("hbe_sym"):
                    continue
                for a in node.names:
                    sub = f"{target}.{a.name}"
                    deps.add(sub if sub in mods else target)
        deps.discard(mod)
        out[mod] = {d for d in deps if d in mods}
    return out


def _layer(mod: str) -> int:
    parts = mod.split(".")
    key = parts[1] if len(parts) > 1 else "__init__"
    assert key in LAYERS, f"module {mod} is in no layer: add it to LAYERS and docs/architecture.md"
    return LAYERS[key]


def test_every_module_has_a_layer():
    for mod in _modules():
        _layer(mod)


def test_no_import_from_a_lower_layer_to_a_higher_one():
    mods = _modules()
    bad = []
    for mod, deps in _imports(mods).items():
        for d in deps:
            if d == "hbe_sym" and mod.startswith("hbe_sym.cli"):
                continue
            if _layer(d) > _layer(mod) and (mod, d) not in UPWARD:
                bad.append(f"{mod} (layer {_layer(mod)}) imports {d} (layer {_layer(d)})")
    assert not bad, "\n".join(sorted(bad))


def test_no_import_circle():
    mods = _modules()
    graph = _imports(mods)
    # a package's __init__ importing its own modules is how packages are made, not a circle
    # unless a module imports back into the package root of a higher package
    state, stack, circles = {}, [], []

    def visit(m):
        state[m] = 1
        stack.append(m)
        for d in sorted(graph.get(m, ())):
            if state.get(d) == 1:
                circles.append(stack[stack.index(d):] + [d])
            elif d not in state:
                visit(d)
        stack.pop()
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m)
    assert not circles, "import circles:\n" + "\n".join(" -> ".join(c) for c in circles)


def test_the_layering_test_sees_a_violation(tmp_path, monkeypatch):
    # the checker itself: an upward import in a lower module is reported
    fake = {"hbe_sym.body.x": tmp_path / "x.py"}
    fake["hbe_sym.body.x"].write_text("from ..sim import simulator\n")
    fake["hbe_sym.sim.simulator"] = tmp_path / "s.py"
    fake["hbe_sym.sim.simulator"].write_text("")
    fake["hbe_sym.sim"] = tmp_path / "__init__.py"
    fake["hbe_sym.sim"].write_text("")
    deps = _imports(fake)
    assert "hbe_sym.sim.simulator" in deps["hbe_sym.body.x"]
    assert _layer("hbe_sym.sim.simulator") > _layer("hbe_sym.body.x")


@pytest.mark.parametrize("room", sorted((ROOT / "templates" / "sim").glob("*.c.j2")), ids=lambda p: p.name)
def test_templates_take_their_layout_from_python(room):
    src = room.read_text()
    # no hand-written strides or table enums: they come from hbe_sym.codegen.layout
    assert not re.search(r"#define\s+\w+_STRIDE\s+\d", src), f"{room.name} defines a stride by hand"
    assert not re.search(r"enum\s*\{\s*CFG_", src), f"{room.name} writes the config enum by hand"
    # table rows are read by column name, not by bare offsets of a table pointer
    for m in re.finditer(r"S(?:->|\.)(mus|mot|rfx|fz|pts|pairs|planes|belts|coord|track)\[[^\]]*\+\s*\d+\]", src):
        pytest.fail(f"{room.name}: bare offset {m.group(0)!r}")


def test_no_module_shadows_the_standard_library():
    # a file run as a script puts its folder first on sys.path: hbe_sym/inspect.py used to
    # shadow the standard library's inspect (``python hbe_sym/inspect.py`` died on import).
    # ``io`` is exempt: the interpreter imports the standard io before any script runs.
    import subprocess
    import sys

    names = {p.stem for p in PKG.glob("*.py")} | {p.name for p in PKG.iterdir() if (p / "__init__.py").is_file()}
    clash = sorted(n for n in names if n in sys.stdlib_module_names and n != "io")
    assert not clash, f"modules named like standard-library modules: {clash}"
    out = subprocess.run([sys.executable, "-m", "hbe_sym.cli", "inspect", "--help"], capture_output=True, text=True,
                         timeout=120, cwd=ROOT)
    assert out.returncode == 0 and "--chain" in out.stdout, out.stderr


def test_lie_is_the_independent_oracle_not_a_second_production_copy():
    # derive keeps its own spatial algebra; lie is what the tests check it against
    users = sorted(m for m, deps in _imports(_modules()).items()
                   if not m.startswith("hbe_sym.lie") and any(d.startswith("hbe_sym.lie") for d in deps))
    assert not users, f"production modules import hbe_sym.lie: {users} (docs/architecture.md)"
