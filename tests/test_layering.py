"""The package's layers, checked from the source with :mod:`ast` (nothing is imported).

The folder tree reads as the pipeline, and each layer imports only from the layers before
it (docs/architecture.md)::

    base (errors, _compat, method, version)
      -> sensors, hands -> configs, conditioning -> envs -> store -> training -> runner
      -> analysis -> report -> cli and the package's Python API (tactopt/__init__.py)

``store`` sits below ``training``: a training run writes its epochs and checkpoints to the
store, and the store needs nothing above ``errors``.

Two rules, for top-level imports and for imports inside functions alike:

1. **No upward import**: a module imports only from its own layer or earlier ones.
2. **No hidden import**: an import inside a function is allowed only when it is a documented
   lazy import of something heavy (:data:`HEAVY`): a heavy third-party package, or a tactopt
   module that pulls in a heavy package the importing module does not already load. An
   import inside a function that dodges a cycle (the imported module already imports the
   importer) or that saves nothing (its module is already loaded) is a finding.
   Standard-library imports inside functions are left alone: they cannot hide a layer.

Known exceptions are listed in :data:`KNOWN` with a reason; those in files other helpers
own carry a TODO for their owner. The last tests prove that the checker flags a new upward
import and a new cycle-dodging import, given as synthetic module source.
"""

from __future__ import annotations

import ast
import functools
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"
ROOT = "tactopt"

#: Layers in pipeline order: module-name prefix -> layer index (the longest prefix wins).
LAYERS: dict[str, int] = {
    "tactopt.errors": 0,
    "tactopt._compat": 0,
    "tactopt.version": 0,  # __version__ alone: read by the store, the report, the results
    "tactopt.method": 0,  # the --method enum, parsed at the CLI's edge; imports only errors
    "tactopt.sensors": 1,
    "tactopt.hands": 1,  # a hand is data: model, sensor taxonomy, channel layout
    "tactopt.configs": 2,
    "tactopt.conditioning": 2,  # masks over a configuration's channels
    "tactopt.envs": 3,
    "tactopt.store": 4,  # below training: runs write their epochs and checkpoints to it
    "tactopt.training": 5,
    "tactopt.runner": 6,
    "tactopt.analysis": 7,
    "tactopt.report": 8,
    "tactopt.cli": 9,
    "tactopt": 9,  # the package's Python API (lazy re-exports); __version__ lives in tactopt.version
}
LAYER_NAMES = (
    "base",
    "sensors",
    "configs",
    "envs",
    "store",
    "training",
    "runner",
    "analysis",
    "report",
    "cli/api",
)

#: Heavy third-party packages: imported inside a function so that ``import tactopt`` and
#: the CLI's light commands (``configs``, ``runs``, ``--help``) do not pay for them.
HEAVY = {
    "torch": "seconds to import; only training and policies need it",
    "tensorboard": "only when a run writes TensorBoard logs",
    "ray": "only with --executor ray",
    "matplotlib": "only when a figure is drawn",
    "plotly": "only when a figure is drawn",
    "mujoco": "only when the hand model is read",
    "mujoco_warp": "the optional warp extra; only when the Warp stepper is built",
    "warp": "the optional warp extra (a 150 MB wheel, kernels compiled on first use)",
    "gymnasium": "only when an env is made",
    "gymnasium_robotics": "only when an env is made",
    "farama_notifications": "part of importing gymnasium_robotics quietly (tactopt._compat)",
    "pandas": "only when a table is built",
    "pyarrow": "only when Parquet is written",
    "sklearn": "only when a model is fitted",
    "scipy": "only when statistics are computed",
    "rich": "only when a table or progress display is shown",
    "numpy": "the store and the CLI's edge stay free of it (a tenth of a second, every command)",
}

#: Known exceptions: (importer, imported module) -> reason. A finding listed here is not a
#: failure; an entry that no longer matches a finding fails, so the list cannot go stale.
#: The TODOs name the helper who owns the file (see the project's notes), not a person.
KNOWN: dict[tuple[str, str], str] = {
    # -- cycles dodged inside a function ------------------------------------------------
    # -- imports inside a function that save nothing: move them to the top ----------------
    ("tactopt.analysis.crossrobot", "tactopt.envs.tasks"): "loaded via the analysis package. TODO(hands)",
    ("tactopt.analysis.crossrobot", "tactopt.runner.specs"): (
        "nothing heavy beyond what the analysis package loads. TODO(hands)"
    ),
    ("tactopt.analysis.designs", "tactopt.analysis.surrogate"): (
        "loaded by the tactopt.analysis package. TODO(designs)"
    ),
    (
        "tactopt.analysis.strategies",
        "tactopt.analysis.csvio",
    ): "loaded by the analysis package. TODO(designs)",
    ("tactopt.analysis.strategies", "tactopt.configs"): "imported at the top already. TODO(designs)",
    ("tactopt.cli.options", "tactopt.hands"): "light (no numpy, no MuJoCo). TODO(cli, shared)",
    ("tactopt.cli.options", "tactopt.hands.spec"): "light. TODO(cli, shared)",
    ("tactopt.cli.look", "tactopt.hands.spec"): "light. TODO(cli, shared)",
    ("tactopt.cli.options", "tactopt.store"): (
        "loaded via the cli package's top-level tactopt.store.base. TODO(cli, shared)"
    ),
    ("tactopt.cli.look", "tactopt.store.export"): "loaded via tactopt.store.base. TODO(cli, shared)",
    ("tactopt.envs.batched", "tactopt.envs.wrappers"): "loaded by the envs package. TODO(conditioning)",
    ("tactopt.envs.cube", "tactopt.hands._mjcf"): "light. TODO(hands)",
    ("tactopt.envs.wrappers", "tactopt.conditioning"): "light (configs only). TODO(conditioning)",
    ("tactopt.envs.wrappers", "tactopt.configs"): "imported at the top already. TODO(conditioning)",
    ("tactopt.envs.wrappers", "tactopt.envs.tasks"): "loaded by the envs package. TODO(conditioning)",
    ("tactopt.report.builders", "tactopt.configs"): "imported at the top already. TODO(pipeline-study)",
    ("tactopt.report.builders", "tactopt.sensors"): "loaded via configs. TODO(pipeline-study)",
    ("tactopt.runner.specs", "tactopt.conditioning"): "loaded via runner.jobs. TODO(runner)",
}


@dataclass(frozen=True)
class Import:
    importer: str
    target: str  # a tactopt module, or a third-party / stdlib module name
    line: int
    function: str | None  # None: top level
    names: tuple[str, ...] = ()


def module_name(path: Path, src: Path) -> str:
    parts = path.relative_to(src).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def parse_imports(name: str, source: str, is_package: bool, modules: set[str]) -> list[Import]:
    """Every import in ``source`` (module ``name``), with the function it sits in, if any.

    ``from pkg import sub`` where ``pkg.sub`` is a module counts as importing ``pkg.sub``.
    Imports under ``if TYPE_CHECKING:`` are skipped (they never run).
    """
    out: list[Import] = []
    package = name if is_package else name.rpartition(".")[0]

    def visit(node: ast.AST, function: str | None) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.If) and "TYPE_CHECKING" in ast.unparse(child.test):
                continue
            if isinstance(child, ast.Import):
                for a in child.names:
                    out.append(Import(name, a.name, child.lineno, function))
            elif isinstance(child, ast.ImportFrom):
                if child.level:
                    base = package.split(".")[: len(package.split(".")) - (child.level - 1)]
                    mod = ".".join([*base, *([child.module] if child.module else [])])
                else:
                    mod = child.module or ""
                names = tuple(a.name for a in child.names)
                subs = [f"{mod}.{n}" for n in names if f"{mod}.{n}" in modules]
                rest = tuple(n for n in names if f"{mod}.{n}" not in modules)
                for s in subs:
                    out.append(Import(name, s, child.lineno, function))
                if rest or not subs:
                    out.append(Import(name, mod, child.lineno, function, rest))
            inner = child.name if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef)) else function
            visit(child, inner)

    visit(ast.parse(source), None)
    return out


@functools.cache
def _parse_cached(name: str, source: str, is_package: bool, modules: frozenset[str]) -> tuple[Import, ...]:
    return tuple(parse_imports(name, source, is_package, set(modules)))


def package_sources(src: Path = SRC) -> dict[str, tuple[str, bool]]:
    """Module name -> (source, is_package) for every module under ``src/tactopt``."""
    return dict(_read_sources(src))


@functools.cache
def _read_sources(src: Path) -> tuple[tuple[str, tuple[str, bool]], ...]:
    return tuple(
        {
            module_name(p, src): (p.read_text(encoding="utf-8"), p.name == "__init__.py")
            for p in sorted((src / ROOT).rglob("*.py"))
        }.items()
    )


def layer_of(module: str) -> int | None:
    parts = module.split(".")
    for i in range(len(parts), 0, -1):
        layer = LAYERS.get(".".join(parts[:i]))
        if layer is not None:
            return layer
    return None


def is_internal(module: str) -> bool:
    return module == ROOT or module.startswith(ROOT + ".")


def is_stdlib(module: str) -> bool:
    return module.split(".")[0] in sys.stdlib_module_names or module == "__future__"


def parents(module: str) -> list[str]:
    parts = module.split(".")
    return [".".join(parts[:i]) for i in range(1, len(parts))]


class Graph:
    """Top-level imports: what importing a module runs, its parent packages included."""

    def __init__(self, imports: list[Import], modules: set[str]):
        self.modules = modules
        self.top: dict[str, set[str]] = {m: set() for m in modules}
        for imp in imports:
            if imp.function is None:
                self.top[imp.importer].add(imp.target)
        self._closure: dict[str, frozenset[str]] = {}

    def closure(self, module: str) -> frozenset[str]:
        """Every module (tactopt and third-party) that ``import module`` loads, itself included."""
        if module not in self._closure:
            seen: set[str] = set()
            stack = [module]
            while stack:
                m = stack.pop()
                if m in seen:
                    continue
                seen.add(m)
                if m in self.modules:
                    stack.extend([*self.top[m], *parents(m)])
            self._closure[module] = frozenset(seen)
        return self._closure[module]

    def imports_back(self, target: str, importer: str) -> bool:
        """Whether importing ``target`` at the top of ``importer`` would import ``importer``.

        That is a cycle: some module that ``target`` loads imports ``importer`` itself. The
        importer's parent packages are already loaded while it runs, so reaching them (and
        the importer, when it is a package of ``target``) through a parent-package edge is
        not one.
        """
        loaded = {importer, *parents(importer)}
        seen: set[str] = set()
        stack = [target]
        while stack:
            m = stack.pop()
            if m in seen or m not in self.modules:
                continue
            seen.add(m)
            if importer in self.top[m]:
                return True
            stack.extend(self.top[m])
            stack.extend(p for p in parents(m) if p not in loaded)
        return False

    def path(self, start: str, goal: str) -> list[str]:
        """One chain of top-level imports by which importing ``start`` loads ``goal``."""
        prev: dict[str, str | None] = {start: None}
        queue = [start]
        while queue:
            m = queue.pop(0)
            if m == goal:
                chain = [m]
                while prev[chain[-1]] is not None:
                    chain.append(prev[chain[-1]])
                return chain[::-1]
            for x in (*sorted(self.top.get(m, ())), *parents(m)):
                if x not in prev:
                    prev[x] = m
                    queue.append(x)
        return []

    def heavy(self, module: str) -> set[str]:
        return {m.split(".")[0] for m in self.closure(module)} & set(HEAVY)


def findings(sources: dict[str, tuple[str, bool]]) -> dict[tuple[str, str], str]:
    """(importer, imported module) -> what is wrong, over every module in ``sources``."""
    modules = frozenset(sources)
    imports = [i for m, (s, pkg) in sources.items() for i in _parse_cached(m, s, pkg, modules)]
    graph = Graph(imports, modules)
    found: dict[tuple[str, str], str] = {}
    unassigned = sorted(m for m in modules if layer_of(m) is None)
    assert not unassigned, f"modules without a layer (add them to LAYERS): {unassigned}"
    by_function: dict[tuple[str, str], list[Import]] = {}
    for imp in imports:
        if imp.function is not None:
            by_function.setdefault((imp.importer, imp.function), []).append(imp)

    for imp in imports:
        where = f"{imp.importer}:{imp.line}" + (f" in {imp.function}()" if imp.function else "")
        if is_internal(imp.target):
            # the package root is the Python API, the top layer (``__version__`` included:
            # read it from tactopt.version)
            lo, hi = layer_of(imp.importer), layer_of(imp.target)
            if hi > lo:
                found[(imp.importer, imp.target)] = (
                    f"{where}: upward import of {imp.target} "
                    f"({LAYER_NAMES[lo]} layer importing from {LAYER_NAMES[hi]})"
                )
                continue
        if imp.function is None or is_stdlib(imp.target):
            continue
        if not is_internal(imp.target):
            if imp.target.split(".")[0] not in HEAVY:
                found[(imp.importer, imp.target)] = (
                    f"{where}: {imp.target} imported inside a function but it is not in HEAVY"
                )
            continue
        if graph.imports_back(imp.target, imp.importer):
            found[(imp.importer, imp.target)] = (
                f"{where}: imported inside a function to dodge a cycle "
                f"({imp.target} already imports {imp.importer})"
            )
            continue
        saves = graph.heavy(imp.target) - graph.heavy(imp.importer)
        if saves:
            continue
        # it comes along with a heavy lazy import of the same function: nothing extra is hidden
        siblings = by_function[(imp.importer, imp.function)]
        if any(
            s.target != imp.target
            and is_internal(s.target)
            and imp.target in graph.closure(s.target)
            and graph.heavy(s.target) - graph.heavy(imp.importer)
            for s in siblings
        ):
            continue
        already = imp.target in graph.closure(imp.importer)
        found[(imp.importer, imp.target)] = f"{where}: {imp.target} imported inside a function " + (
            "although the module already loads it at import time ("
            + " -> ".join(graph.path(imp.importer, imp.target))
            + ")"
            if already
            else "but it pulls in nothing heavy the module does not load already (move it to the top)"
        )
    return found


def test_every_module_has_a_layer_and_the_layers_hold():
    found = findings(package_sources())
    new = {k: v for k, v in found.items() if k not in KNOWN}
    assert not new, "layering findings (fix them, or list them in KNOWN with a reason):\n" + "\n".join(
        sorted(new.values())
    )


def test_known_exceptions_are_still_needed():
    found = findings(package_sources())
    stale = sorted(f"{a} -> {b}" for a, b in KNOWN if (a, b) not in found)
    assert not stale, f"KNOWN entries that no longer match a finding (remove them): {stale}"


def _with(extra: dict[str, str]) -> dict[str, tuple[str, bool]]:
    sources = package_sources()
    sources.update({m: (s, False) for m, s in extra.items()})
    return sources


def test_a_new_upward_import_is_flagged():
    # a sensors module that reaches up into analysis, at top level and inside a function
    src = (
        "from tactopt.analysis.stats import stars\n"
        "def f():\n"
        "    from tactopt.report import build_report\n"
        "    return build_report\n"
    )
    found = findings(_with({"tactopt.sensors.upward": src}))
    assert (
        "upward import of tactopt.analysis.stats"
        in found[("tactopt.sensors.upward", "tactopt.analysis.stats")]
    )
    assert "sensors layer importing from report" in found[("tactopt.sensors.upward", "tactopt.report")]
    # the same imports one layer up from where they point are fine
    ok = findings(_with({"tactopt.report.fine": "from tactopt.analysis.stats import stars\n"}))
    assert not [k for k in ok if k[0] == "tactopt.report.fine"]


def test_a_cycle_dodging_or_needless_function_import_is_flagged():
    # tactopt.store.base is imported by the store package; importing the package inside a
    # function of a module it imports is a hidden cycle
    a = "from tactopt.errors import InputError\n"
    b = "import tactopt.store.cyc_a\n"
    a_lazy = a + "def f():\n    from tactopt.store import cyc_b\n    return cyc_b\n"
    found = findings(_with({"tactopt.store.cyc_a": a_lazy, "tactopt.store.cyc_b": b}))
    assert "dodge a cycle" in found[("tactopt.store.cyc_a", "tactopt.store.cyc_b")]
    # a light module imported inside a function, no cycle: it belongs at the top
    light = "def f():\n    from tactopt.method import Method\n    return Method\n"
    found = findings(_with({"tactopt.sensors.light": light}))
    assert "pulls in nothing heavy" in found[("tactopt.sensors.light", "tactopt.method")]
    # ... and one the module loads anyway (the store package loads errors) saves nothing
    again = "def f():\n    from tactopt.errors import InputError\n    return InputError\n"
    found = findings(_with({"tactopt.store.again": again}))
    assert "already loads it" in found[("tactopt.store.again", "tactopt.errors")]
    # a documented heavy import inside a function is fine: third-party, or a tactopt module
    # that brings torch to a module without it (a top-layer module: its closure is empty)
    heavy = (
        "def f():\n    import torch\n    return torch\n"
        "def g():\n    from tactopt.training.ddpg_her import DDPGHer\n    return DDPGHer\n"
    )
    found = findings(_with({"tactopt.notebook": heavy}))
    assert not [k for k in found if k[0] == "tactopt.notebook"]
    # a third-party import that is not documented as heavy is flagged
    found = findings(_with({"tactopt.store.odd": "def f():\n    import yaml\n    return yaml\n"}))
    assert "not in HEAVY" in found[("tactopt.store.odd", "yaml")]


def import_circles(sources: dict[str, tuple[str, bool]]) -> list[list[str]]:
    """Circles of top-level imports between tactopt modules (each as a list of modules).

    Only the imports a module writes count, not the implicit import of its parent
    packages: ``hands/__init__`` importing ``hands.shadow``, which imports ``hands.base``, is
    no circle, but ``shadow`` importing ``tactopt.hands`` back would be one. Found as the
    strongly connected components of more than one module (Tarjan's algorithm), plus any
    module that imports itself.
    """
    modules = frozenset(sources)
    edges: dict[str, set[str]] = {m: set() for m in modules}
    for m, (src, pkg) in sources.items():
        for imp in _parse_cached(m, src, pkg, modules):
            if imp.function is None and imp.target in modules and imp.target != m:
                edges[m].add(imp.target)
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    circles: list[list[str]] = []

    def strongconnect(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(edges[v]):
            if w not in index:
                strongconnect(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                circles.append(sorted(component))

    for v in sorted(modules):
        if v not in index:
            strongconnect(v)
    return circles


def test_no_import_circles():
    """Issue 25: each module imports only what sits below it, so the imports form no circle."""
    circles = import_circles(package_sources())
    assert not circles, "import circles (break them: move what both sides need below both):\n" + "\n".join(
        " <-> ".join(c) for c in circles
    )


def test_a_new_import_circle_is_found():
    a = "import tactopt.store.circ_b\n"
    b = "from tactopt.store import circ_c\n"
    c = "from tactopt.store.circ_a import x\n"
    circles = import_circles(
        _with({"tactopt.store.circ_a": a, "tactopt.store.circ_b": b, "tactopt.store.circ_c": c})
    )
    assert ["tactopt.store.circ_a", "tactopt.store.circ_b", "tactopt.store.circ_c"] in circles
    # a module importing its parent package's other module is no circle
    assert not import_circles(_with({"tactopt.store.circ_d": "from tactopt.store import base\n"}))


@pytest.mark.parametrize("name", ["tactopt.sensors.shadow", "tactopt.cli", "tactopt"])
def test_layer_of(name):
    assert layer_of(name) is not None
