"""The package's rooms: imports flow one way (tested over the source with ``ast``), each room says what it is."""

from __future__ import annotations

import ast
import importlib
import re
from pathlib import Path

import pytest

PACKAGE = Path(importlib.import_module("amfc_pin").__file__).parent
# From the bottom up; a module may import from its own room and the rooms below it, never above.
LAYERS = {
    "errors": 0,
    "validate": 0,
    "paper": 0,
    "jit": 0,
    "signals": 0,
    "outputs": 0,
    "dynamics": 1,
    "control": 2,
    "plant": 3,
    "engine": 4,
    "opcount": 5,
    "study": 6,
    "report": 7,
    "bench": 8,
    "cli": 9,
    "__main__": 10,
}


def module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def imports_of(path: Path) -> set[str]:
    """Every amfc_pin module ``path`` imports (relative imports resolved), at any depth of the file."""
    name = module_name(path)
    modules = {module_name(p) for p in PACKAGE.rglob("*.py")}
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            found |= {alias.name for alias in node.names if alias.name.startswith("amfc_pin")}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if target.startswith("amfc_pin"):
                submodules = {f"{target}.{alias.name}" for alias in node.names} & modules
                # ``from package import submodule`` needs the submodule; the package is already loading.
                found |= submodules if len(submodules) == len(node.names) else {target, *submodules}
    modules = {module_name(p) for p in PACKAGE.rglob("*.py")}
    return {m for m in found if m in modules and m != name}


def graph() -> dict[str, set[str]]:
    return {module_name(p): imports_of(p) for p in PACKAGE.rglob("*.py") if "benchmarks" not in p.parts}


def layer(module: str) -> int:
    return LAYERS[module.split(".")[1]]


def test_every_module_is_in_a_room() -> None:
    for module in graph():
        if module != "amfc_pin":
            assert module.split(".")[1] in LAYERS, f"{module} is in no room of LAYERS"


def test_no_module_imports_from_a_room_above_its_own() -> None:
    for module, imported in graph().items():
        if module == "amfc_pin":  # the facade: its names are imported lazily, on first use
            continue
        for target in imported:
            if target == "amfc_pin":
                continue
            assert layer(target) <= layer(module), f"{module} (room {layer(module)}) imports {target}"


def test_no_import_circle() -> None:
    edges = graph()
    state: dict[str, int] = {}

    def visit(node: str, path: list[str]) -> None:
        state[node] = 1
        for nxt in sorted(edges.get(node, ())):
            if nxt == "amfc_pin":
                continue
            if state.get(nxt) == 1:
                pytest.fail("import circle: " + " -> ".join([*path, node, nxt]))
            if nxt not in state:
                visit(nxt, [*path, node])
        state[node] = 2

    for module in sorted(edges):
        if module not in state and module != "amfc_pin":
            visit(module, [])


def test_the_checker_sees_an_upward_import(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # A checker that cannot fail proves nothing: plant importing the CLI must be seen.
    fake = tmp_path / "amfc_pin"
    (fake / "plant").mkdir(parents=True)
    (fake / "cli").mkdir()
    for path in (fake / "__init__.py", fake / "plant" / "__init__.py", fake / "cli" / "__init__.py"):
        path.write_text("")
    (fake / "cli" / "main.py").write_text("")
    (fake / "plant" / "sim.py").write_text("from ..cli.main import x\n")
    monkeypatch.setattr(__import__(__name__), "PACKAGE", fake)
    with pytest.raises(AssertionError, match=r"amfc_pin.plant.sim \(room 3\) imports amfc_pin.cli.main"):
        test_no_module_imports_from_a_room_above_its_own()


@pytest.mark.parametrize("room", [room for room in LAYERS if (PACKAGE / room).is_dir()])
def test_each_room_has_a_one_line_docstring(room: str) -> None:
    doc = ast.get_docstring(ast.parse((PACKAGE / room / "__init__.py").read_text(encoding="utf-8")))
    assert doc, room
    assert len(doc.splitlines()[0]) > 20, room


PUMA_BRANCH = re.compile(r"""(==|!=)\s*("puma600"|'puma600'|PUMA\b)|("puma600"|PUMA\b)\s*(==|!=)""")


def puma_branches(root: Path) -> list[str]:
    return [f"{path.relative_to(root)}:{n}" for path in sorted(root.rglob("*.py"))
            for n, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1)
            if PUMA_BRANCH.search(line)]  # fmt: skip


def test_a_robot_carries_its_defaults_no_study_or_command_branches_on_the_puma(tmp_path: Path) -> None:
    """The studies and the commands ask the arm (its Robot fields), never whether it is the PUMA."""
    assert not [hit for room in ("study", "cli", "report", "engine") for hit in puma_branches(PACKAGE / room)]
    (tmp_path / "m.py").write_text('if robot == "puma600":\n    pass\nif spec.robot != PUMA:\n    pass\n')
    assert puma_branches(tmp_path) == ["m.py:1", "m.py:3"]  # the check sees both spellings


def direct_scipy_imports(folder: Path) -> list[str]:
    """``import scipy…`` and ``from scipy… import`` statements under ``folder``, as ``file:line``."""
    hits = []
    for path in sorted(folder.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else []
            if isinstance(node, ast.ImportFrom) and not node.level:
                names = [node.module or ""]
            if any(n == "scipy" or n.startswith("scipy.") for n in names):
                hits.append(f"{path.relative_to(folder)}:{node.lineno}")
    return hits


def test_scipy_loads_only_through_signals_load(tmp_path: Path) -> None:
    """scipy is imported at its first use, after the start-up's imports: through ``signals.load``, whose
    deferred block keeps SIGINT and SIGTERM out of the threads its BLAS starts (tests/test_quiet_signals.py)."""
    assert direct_scipy_imports(PACKAGE) == []
    (tmp_path / "m.py").write_text("import numpy\nimport scipy.optimize\n\ndef f():\n    from scipy import stats\n")
    assert direct_scipy_imports(tmp_path) == ["m.py:2", "m.py:5"]  # the check sees both forms
