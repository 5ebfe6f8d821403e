"""The package's structure: no import circle, no import up a layer, few local imports; no
import circle among the scripts of ``experiments/`` and ``tests/`` either.

The layers are those of the README's "Layout" section, from the bottom: a module may import
from its own layer and the layers below it, never from a layer above.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1] / "lpopt"

#: Bottom to top; a name ending in ".*" stands for a package and all its modules.
LAYERS = [
    ("core", ["lpopt", "lpopt.errors", "lpopt._io", "lpopt._lazy", "lpopt.checks",
              "lpopt.config", "lpopt.provenance", "lpopt.cluster",
              "lpopt._isolate"]),
    ("problem", ["lpopt.problem", "lpopt.reduce", "lpopt.problem_io", "lpopt.orlib",
                 "lpopt.zeta"]),
    ("solvers", ["lpopt.solvers.*"]),
    ("geometry", ["lpopt.geometry.*"]),
    ("scenario", ["lpopt.scenario"]),
    ("sensors", ["lpopt.sensors.*"]),
    ("clauses", ["lpopt._kernels", "lpopt.clauses", "lpopt.clause_jobs", "lpopt.coverage",
                 "lpopt.cache"]),
    ("analysis", ["lpopt.missed", "lpopt.verify"]),
    ("facade", ["lpopt.placement", "lpopt.budget", "lpopt.guarantee"]),
    ("outputs", ["lpopt.plotting", "lpopt.tables", "lpopt.markers", "lpopt.pareto_figure"]),
    ("cli", ["lpopt.cli.*", "lpopt.__main__"]),
]

# The only imports allowed inside functions: optional heavy dependencies, each commented.
LOCAL_IMPORTS_ALLOWED = {"numba", "cvxpy", "skimage", "skimage.morphology",
                         "skimage.segmentation", "distributed", "pandas"}


def _modules() -> dict[str, Path]:
    out = {}
    for f in sorted(ROOT.rglob("*.py")):
        rel = f.relative_to(ROOT.parent).with_suffix("")
        parts = list(rel.parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = f
    return out


MODULES = _modules()


def _layer(mod: str) -> int:
    for i, (_, names) in enumerate(LAYERS):
        for n in names:
            if mod == n or (n.endswith(".*") and (mod == n[:-2] or mod.startswith(n[:-1]))):
                return i
    raise AssertionError(f"module {mod} is in no layer of the README's Layout")


def _edges(mod: str, path: Path) -> set[str]:
    """lpopt modules that ``mod`` imports by an import statement anywhere in its file."""
    tree = ast.parse(path.read_text())
    package = mod if path.name == "__init__.py" else mod.rpartition(".")[0]
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names if a.name.split(".")[0] == "lpopt"}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[:len(package.split(".")) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if target.split(".")[0] != "lpopt":
                continue
            subs = [f"{target}.{a.name}" for a in node.names if f"{target}.{a.name}" in MODULES]
            found |= set(subs) if subs and len(subs) == len(node.names) else {target, *subs}
    found.discard(mod)
    return {m for m in found if m in MODULES}


GRAPH = {m: _edges(m, p) for m, p in MODULES.items()}


def test_every_module_is_in_a_layer():
    for mod in MODULES:
        _layer(mod)


def test_no_import_goes_up_a_layer():
    bad = [(m, t) for m, ts in GRAPH.items() for t in ts if _layer(t) > _layer(m)]
    assert not bad, "imports from a lower layer to a higher one: " + ", ".join(
        f"{m} ({LAYERS[_layer(m)][0]}) -> {t} ({LAYERS[_layer(t)][0]})" for m, t in bad)


def _first_circle(graph: dict[str, set[str]]) -> list[str] | None:
    """An import circle of ``graph`` (module -> modules it imports) as a path, or None."""
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(m):
        state[m] = 1
        stack.append(m)
        for t in sorted(graph[m]):
            if state.get(t) == 1:
                return stack[stack.index(t):] + [t]
            if t not in state:
                found = visit(t)
                if found:
                    return found
        stack.pop()
        state[m] = 2
        return None

    for m in sorted(graph):
        if m not in state:
            found = visit(m)
            if found:
                return found
    return None


def test_no_import_circle():
    # A package importing its own submodules and a submodule using a name of its package
    # is not a circle unless the name itself comes back: count only edges that are not
    # "submodule -> its own parent package".
    graph = {m: {t for t in ts if not m.startswith(t + ".")} for m, ts in GRAPH.items()}
    circle = _first_circle(graph)
    assert circle is None, "import circle: " + " -> ".join(circle)


def _script_graph(folder: Path) -> dict[str, set[str]]:
    """The scripts of a flat folder (experiments/, tests/) and the ones each imports by name
    (anywhere in its file: a function-local import closes a circle too)."""
    files = {f.stem: f for f in sorted(folder.glob("*.py"))}
    graph = {}
    for name, path in files.items():
        found = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                found |= {a.name.split(".")[0] for a in node.names}
            elif isinstance(node, ast.ImportFrom) and not node.level and node.module:
                found.add(node.module.split(".")[0])
        graph[name] = (found & set(files)) - {name}
    return graph


@pytest.mark.parametrize("folder", ["experiments", "tests"])
def test_no_import_circle_among_the_scripts(folder):
    graph = _script_graph(ROOT.parent / folder)
    circle = _first_circle(graph)
    assert circle is None, f"import circle in {folder}/: " + " -> ".join(circle)
    # and no test file imports another test file: shared code lives in _helpers.py
    if folder == "tests":
        assert not {(m, t) for m, ts in graph.items() for t in ts if t.startswith("test_")}


def test_the_circle_finder_finds_a_circle():
    assert _first_circle({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": set()}) == ["a", "b", "c",
                                                                               "a"]
    assert _first_circle({"a": {"b"}, "b": set(), "c": {"a", "b"}}) is None


def test_function_local_imports_are_few_and_for_heavy_optional_dependencies():
    local = []
    for mod, path in MODULES.items():
        tree = ast.parse(path.read_text())
        lines = path.read_text().splitlines()
        for fn in ast.walk(tree):
            if not isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
                continue
            for node in ast.walk(fn):
                if isinstance(node, ast.Import):
                    names = [a.name for a in node.names]
                elif isinstance(node, ast.ImportFrom):
                    names = [("." * node.level) + (node.module or "")]
                else:
                    continue
                # a comment on the line, or above the run of import lines it belongs to
                i = node.lineno - 1
                commented = "#" in lines[i]
                while not commented and i > 0 and lines[i - 1].strip().startswith(
                        ("import ", "from ", "#")):
                    i -= 1
                    commented = lines[i].strip().startswith("#")
                local.append((mod, node.lineno, names, commented))
    # 9: main's 8 and numba once in lpopt._lazy (every compiled kernel of the package
    # imports numba there, on its first call)
    assert len({(mod, line) for mod, line, _, _ in local}) <= 9, local
    for mod, line, names, commented in local:
        assert set(names) <= LOCAL_IMPORTS_ALLOWED, f"{mod}:{line} imports {names} locally"
        assert commented, f"{mod}:{line}: a local import needs a comment saying why"


#: Imports the third-party packages once, then forks a child per module given, which imports
#: that module into an interpreter holding no module of lpopt. A fresh interpreter per
#: module costs 0.5-2 s of third-party imports each time; the fork finds the same import
#: circles and missing names.
_FORK_IMPORTS = r"""
import importlib, os, sys, traceback
for dep in ("numpy", "scipy.sparse", "scipy.optimize", "scipy.spatial", "pandas", "shapely",
            "numba", "cvxpy", "highspy", "matplotlib.pyplot", "click", "tqdm", "yaml",
            "distributed"):
    try:
        importlib.import_module(dep)
    except ImportError:
        pass
assert not [m for m in sys.modules if m == "lpopt" or m.startswith("lpopt.")]
sys.stdout.flush(); sys.stderr.flush()
for mod in sys.argv[1:]:
    pid = os.fork()
    if pid == 0:
        code = 0
        try:
            importlib.import_module(mod)
        except BaseException:
            print(f"--- {mod}", file=sys.stderr)
            traceback.print_exc()
            code = 1
        sys.stderr.flush()
        os._exit(code)
    _, status = os.waitpid(pid, 0)
    if status != 0:
        print(mod)
"""


@pytest.mark.slow
def test_every_module_imports_in_a_fresh_interpreter():
    mods = [m for m in MODULES if not m.endswith("__main__")]
    r = subprocess.run([sys.executable, "-c", _FORK_IMPORTS, *mods], capture_output=True,
                       text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    failed = r.stdout.split()
    assert not failed, (failed, r.stderr[-3000:])
