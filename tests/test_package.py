"""The package's structure, checked from its source: no import cycle between its modules, no dependency's private
API, the grain-law registry, and the size limits of STYLE.md (modules <= 500 lines, functions <= 60 lines unless
a ``long:`` comment says why).

Each check is a small function of a source tree, so that a test can also show that it fails on a synthetic tree
that breaks the rule (a check that cannot fail checks nothing).
"""

from __future__ import annotations

import ast
import importlib.util
import math
import pathlib
import re
import sys
import textwrap
import tomllib

import pytest

import naraehon_fit
from naraehon_fit.errors import InputError
from naraehon_fit.physics.grains import GrainLaw, get_law, law_names, register, registry

PACKAGE_DIR = pathlib.Path(naraehon_fit.__file__).resolve().parent
MAX_MODULE_LINES = 500
MAX_FUNCTION_LINES = 60


# --- the import graph -----------------------------------------------------------------------------------------


def _module_names(root: pathlib.Path, package: str) -> dict[str, pathlib.Path]:
    """Dotted module name -> file, for every ``.py`` file of the package under ``root`` (``__init__`` files
    named by their package)."""
    names: dict[str, pathlib.Path] = {}
    for path in sorted((root / package).rglob("*.py")):
        parts = list(path.relative_to(root).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        names[".".join(parts)] = path
    return names


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def _imports(tree: ast.AST) -> list[ast.Import | ast.ImportFrom]:
    """Every import statement, at module level or inside functions, except those under ``if TYPE_CHECKING:``
    (they never run)."""
    found: list[ast.Import | ast.ImportFrom] = []

    def visit(node: ast.AST) -> None:
        if isinstance(node, ast.If) and _is_type_checking(node.test):
            for child in node.orelse:
                visit(child)
            return
        if isinstance(node, ast.Import | ast.ImportFrom):
            found.append(node)
        for child in ast.iter_child_nodes(node):
            visit(child)

    visit(tree)
    return found


def _resolve(module: str, is_package: bool, node: ast.Import | ast.ImportFrom, known: set[str]) -> set[str]:
    """The package modules that one import statement in ``module`` loads, by name.

    ``import a.b.c`` and ``from a.b import c`` load a.b.c (when it is a module, else a.b); the parents that Python
    imports on the way (a, a.b) are not counted: a subpackage's ``__init__`` is an edge only for a module that
    imports from the subpackage itself, e.g. ``from naraehon_fit.physics import rho_dt``.
    """
    if isinstance(node, ast.Import):
        targets = [alias.name for alias in node.names]
    else:
        base = node.module or ""
        if node.level:
            here = module.split(".") if is_package else module.split(".")[:-1]
            here = here[: len(here) - (node.level - 1)]
            base = ".".join(here + ([base] if base else []))
        targets = [f"{base}.{alias.name}" if f"{base}.{alias.name}" in known else base for alias in node.names]
    out: set[str] = set()
    for target in targets:
        while target and target not in known:
            target = target.rpartition(".")[0]
        if target:
            out.add(target)
    return out


def import_graph(root: pathlib.Path, package: str) -> dict[str, set[str]]:
    """Module -> the package modules it imports (see :func:`_resolve`), self-imports left out."""
    files = _module_names(root, package)
    known = set(files)
    graph: dict[str, set[str]] = {}
    for name, path in files.items():
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        edges: set[str] = set()
        for node in _imports(tree):
            edges |= _resolve(name, path.name == "__init__.py", node, known)
        graph[name] = edges - {name}
    return graph


def find_cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan), each sorted: every import cycle
    lies inside one."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    on_stack: set[str] = set()
    stack: list[str] = []
    components: list[list[str]] = []
    counter = 0

    def connect(v: str) -> None:
        nonlocal counter
        index[v] = low[v] = counter
        counter += 1
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                connect(w)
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
                components.append(sorted(component))

    limit = sys.getrecursionlimit()
    sys.setrecursionlimit(max(limit, 10 * len(graph) + 100))
    try:
        for v in sorted(graph):
            if v not in index:
                connect(v)
    finally:
        sys.setrecursionlimit(limit)
    return components


def one_cycle(graph: dict[str, set[str]], component: list[str]) -> list[str]:
    """A shortest import chain from the first module of a strongly connected component back to itself."""
    start = component[0]
    members = set(component)
    previous: dict[str, str] = {}
    queue = [start]
    while queue:
        v = queue.pop(0)
        for w in sorted(graph[v] & members):
            if w == start:
                chain = [v]
                while chain[-1] != start:
                    chain.append(previous[chain[-1]])
                return [start, *reversed(chain[:-1]), start] if v != start else [start, start]
            if w not in previous:
                previous[w] = v
                queue.append(w)
    return component


def test_the_import_graph_has_no_cycle():
    graph = import_graph(PACKAGE_DIR.parent, "naraehon_fit")
    assert "naraehon_fit.physics.dipole" in graph  # the walk found the package
    cycles = find_cycles(graph)
    assert cycles == [], "import cycles, e.g. " + "; ".join(" -> ".join(one_cycle(graph, c)) for c in cycles)


def test_the_cycle_check_finds_a_cycle(tmp_path):
    """A synthetic package whose modules import each other (one of them inside a function, one through the
    subpackage's __init__) is reported; the same package without the back edge is not."""
    pkg = tmp_path / "cyc"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "a.py").write_text("from cyc.sub import f\n")
    (pkg / "sub" / "__init__.py").write_text("from cyc.sub.c import f as f\n")
    (pkg / "sub" / "c.py").write_text("def f():\n    from . import d\n    return d\n")
    (pkg / "sub" / "d.py").write_text("import cyc.a\n")
    graph = import_graph(tmp_path, "cyc")
    cycles = find_cycles(graph)
    assert cycles == [["cyc.a", "cyc.sub", "cyc.sub.c", "cyc.sub.d"]]
    assert one_cycle(graph, cycles[0]) == ["cyc.a", "cyc.sub", "cyc.sub.c", "cyc.sub.d", "cyc.a"]
    (pkg / "sub" / "d.py").write_text("import math\n")
    assert find_cycles(import_graph(tmp_path, "cyc")) == []


# --- no dependency's private API ------------------------------------------------------------------------------

_PRIVATE_PATTERNS = (
    (r"\boptimistix\._", "optimistix private module or name"),
    (r"\bequinox\._", "equinox private module or name"),
    # an optimistix solution's result (sol.result._value, result._value), not any attribute called _value
    (r"(?i)\bresults?\._value\b", "the private value of an optimistix RESULTS"),
    (r"\b_index_to_message\b", "optimistix RESULTS._index_to_message"),
)


def private_api_uses(source: str) -> list[str]:
    """The uses of a dependency's private API in one module's source: the patterns above, and ``alias._name``
    for every alias the module binds to optimistix or equinox (``import optimistix as optx``)."""
    patterns = list(_PRIVATE_PATTERNS)
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name in ("optimistix", "equinox") and alias.asname:
                    patterns.append((rf"\b{re.escape(alias.asname)}\._", f"{alias.name} private name"))
    found = []
    for lineno, line in enumerate(source.splitlines(), 1):
        code = line.split("#", 1)[0]
        for pattern, what in patterns:
            if re.search(pattern, code):
                found.append(f"line {lineno}: {what}: {line.strip()}")
    return found


def test_no_private_api_of_a_dependency():
    offenders = {}
    for path in sorted(PACKAGE_DIR.rglob("*.py")):
        uses = private_api_uses(path.read_text(encoding="utf-8"))
        if uses:
            offenders[str(path.relative_to(PACKAGE_DIR.parent))] = uses
    assert offenders == {}


def test_the_private_api_check_finds_uses():
    source = textwrap.dedent(
        """
        import optimistix as optx
        from equinox._module import Module
        ok = sol.result == optx.RESULTS.successful  # optx._ in a comment is fine
        bad = sol.result._value
        msg = optx.RESULTS._index_to_message[0]
        """
    )
    uses = private_api_uses(source)
    assert len(uses) == 3
    assert "equinox private" in uses[0] and "._value" in uses[1] and "_index_to_message" in uses[2]
    assert private_api_uses("import optimistix as optx\nx = optx.RESULTS.successful\nself._value = 1\n") == []


# --- the grain-law registry -----------------------------------------------------------------------------------


def _closed_form(name: str, d: float, d_ref: float, exponent: float) -> tuple[float, float]:
    """MODEL.md note 4, written out per law: the paper's R_d / sigma_p is R_d (d_ref/d)^1; the power law frees the
    exponent, R_d (d_ref/d)^k; the scattering law moves it to sigma_s'(d) = sigma_s'_ref (d_ref/d)^gamma.
    Returns (sigma_s' multiplier, darkening factor). A new law adds its closed form here."""
    ratio = d_ref / d
    forms = {
        "paper": (1.0, ratio),
        "power": (1.0, ratio**exponent),
        "scattering": (ratio**exponent, 1.0),
        "hapke": (ratio**exponent, 1.0),  # its terms are its weak-absorption limit; the exact map is coefficients
    }
    if name not in forms:
        pytest.fail(f"grain law {name!r} has no closed form in tests/test_package.py::_closed_form")
    return forms[name]


@pytest.mark.parametrize("name", law_names())
def test_every_law_is_the_identity_at_the_reference_size(name):
    law = get_law(name)
    for d_ref in (5.0, 30.0):
        s_mult, dark = law.terms(d_ref, d_ref, 0.7)
        assert float(s_mult) == pytest.approx(1.0, abs=1e-15)
        assert float(dark) == pytest.approx(1.0, abs=1e-15)


@pytest.mark.parametrize("name", law_names())
def test_every_law_matches_its_closed_form(name):
    law = get_law(name)
    for d, d_ref, exponent in ((50.0, 10.0, 1.3), (5.0, 30.0, 0.6), (100.0, 7.0, 2.0)):
        expected = _closed_form(name, d, d_ref, exponent)
        got = law.terms(d, d_ref, exponent if law.exponent is not None else None)
        assert [float(v) for v in got] == pytest.approx(list(expected), rel=1e-13)
        assert math.isfinite(float(got[0])) and math.isfinite(float(got[1]))


_TEMPORARY_LAW = '''
from naraehon_fit.physics.grains import GrainLaw, register


@register
class HalfLaw(GrainLaw):
    """A test law: the subsurface term halved at every size other than the reference."""

    name = "test-half"
    summary = "R_d / 2 away from d_ref (a test law)"
    exponent = None
    acts_on = "darkening"

    def terms(self, d_um, d_ref_um, exponent):
        return 1.0, 1.0 if d_um == d_ref_um else 0.5
'''


def test_a_law_in_a_new_module_is_found(tmp_path, monkeypatch):
    """Adding a law is one module with a registered class: get_law and law_names find it (the registry is
    restored afterwards)."""
    monkeypatch.setattr(registry, "_LAWS", dict(registry._LAWS))
    path = tmp_path / "half_law.py"
    path.write_text(_TEMPORARY_LAW)
    spec = importlib.util.spec_from_file_location("half_law", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    law = get_law("test-half")
    assert isinstance(law, GrainLaw) and type(law) is module.HalfLaw
    assert law_names()[-1] == "test-half"
    assert law.terms(20.0, 10.0, None) == (1.0, 0.5)
    assert not law.needs_several_sizes
    monkeypatch.undo()
    assert "test-half" not in law_names()


def test_an_unknown_law_names_the_valid_ones():
    with pytest.raises(InputError) as info:
        get_law("nope")
    message = str(info.value)
    assert "nope" in message
    for name in law_names():
        assert repr(name) in message


def test_a_name_is_registered_once(monkeypatch):
    monkeypatch.setattr(registry, "_LAWS", dict(registry._LAWS))
    with pytest.raises(ValueError, match="registered twice"):

        @register
        class Impostor(GrainLaw):
            name = "paper"
            summary = "not the paper's law"
            exponent = None
            acts_on = "darkening"

            def terms(self, d_um, d_ref_um, exponent):
                return 1.0, 1.0


# --- sizes of modules and functions ---------------------------------------------------------------------------


def size_offenders(root: pathlib.Path) -> list[str]:
    """Modules over MAX_MODULE_LINES lines, and functions over MAX_FUNCTION_LINES lines (def line to last line)
    without a comment containing ``long:`` on the def line or the line above it (above its decorators)."""
    offenders = []
    for path in sorted(root.rglob("*.py")):
        text = path.read_text(encoding="utf-8")
        lines = text.splitlines()
        where = path.relative_to(root.parent)
        if len(lines) > MAX_MODULE_LINES:
            offenders.append(f"{where}: {len(lines)} lines (module)")
        for node in ast.walk(ast.parse(text)):
            if not isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                continue
            length = (node.end_lineno or node.lineno) - node.lineno + 1
            if length <= MAX_FUNCTION_LINES:
                continue
            first = min([node.lineno] + [d.lineno for d in node.decorator_list])
            nearby = [lines[node.lineno - 1], lines[first - 2] if first >= 2 else ""]
            if not any("#" in line and "long:" in line.split("#", 1)[1] for line in nearby):
                offenders.append(f"{where}:{node.lineno}: {node.name}, {length} lines (function)")
    return offenders


def test_modules_and_functions_are_short():
    assert size_offenders(PACKAGE_DIR) == []


def test_the_size_check_finds_offenders(tmp_path):
    pkg = tmp_path / "big"
    pkg.mkdir()
    body = "\n".join(f"    x{i} = {i}" for i in range(MAX_FUNCTION_LINES))
    (pkg / "f.py").write_text(
        f"def long_one():\n{body}\n\n\n# long: a table, one line per entry\ndef excused():\n{body}\n"
    )
    (pkg / "g.py").write_text("x = 1\n" * (MAX_MODULE_LINES + 1))
    assert size_offenders(pkg) == [
        f"big/f.py:1: long_one, {MAX_FUNCTION_LINES + 1} lines (function)",
        f"big/g.py: {MAX_MODULE_LINES + 1} lines (module)",
    ]


# --- packaging ------------------------------------------------------------------------------------------------


def test_the_package_ships_its_type_marker():
    """py.typed (PEP 561) exists and is in the package data that setuptools ships."""
    assert (PACKAGE_DIR / "py.typed").is_file()
    pyproject = tomllib.loads((PACKAGE_DIR.parent / "pyproject.toml").read_text(encoding="utf-8"))
    assert "py.typed" in pyproject["tool"]["setuptools"]["package-data"]["naraehon_fit"]
