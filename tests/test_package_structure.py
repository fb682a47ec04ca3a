"""Issue 22: the package's structure, read from its source (no import is executed).

* No import cycles: the graph of every import in the package (module level and inside functions, where
  most of ours are lazy) has no strongly connected component of more than one module.
* No private imports across packages: a module of one sub-package (``hai_analysis.certify``, ``validate``,
  ...) or of the top level never imports a private module (``_name``) of another sub-package; what another
  package needs is public API of its own package.  (The top level's shared private modules, ``_errors``,
  ``_input``, ``_atomic``, ..., are the parent's and every sub-package may use them.)
* The claims kernel: margins are recomputed only by ``hai_analysis.certify.core`` (``margin_of`` is named
  nowhere else), and outside it no semidefinite constraint is written by hand: no cvxpy ``>>``/``<<``
  (search bounds are :class:`~hai_analysis.certify.core.Bound` entries given to the kernel) and no Clarabel
  cone (the SDPs assembled without cvxpy are read from claims by ``core.conic_data``).
"""

import ast
import re
from pathlib import Path

PKG = Path(__file__).resolve().parent.parent / "hai_analysis"
#: The kernel's modules that write Clarabel cones (from claims and bounds) and cvxpy constraints.
CONE_WRITERS = {"hai_analysis.certify.core._conic"}
SDP_WRITERS = {"hai_analysis.certify.core._claims"}


def _modules() -> dict[str, Path]:
    out = {}
    for p in PKG.rglob("*.py"):
        parts = list(p.relative_to(PKG.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = p
    return out


MODULES = _modules()


def _imports(name: str, path: Path) -> set[str]:
    is_pkg = path.name == "__init__.py"
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = name.split(".") if is_pkg else name.split(".")[:-1]
                base = base[:len(base) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            for alias in node.names:
                full = f"{target}.{alias.name}"
                if full in MODULES:
                    out.add(full)
                elif target in MODULES:
                    out.add(target)
        elif isinstance(node, ast.Import):
            out.update(a.name for a in node.names if a.name in MODULES)
    out.discard(name)
    return out


GRAPH = {m: _imports(m, p) for m, p in MODULES.items()}


def _cycles() -> list[list[str]]:
    index, low, stack, on, out, counter = {}, {}, [], set(), [], [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in GRAPH[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in GRAPH:
        if v not in index:
            visit(v)
    return out


def _package(name: str) -> str:
    """The sub-package a module belongs to ('' for the top level's own modules)."""
    parts = name.split(".")
    if len(parts) == 1:
        return ""
    if len(parts) == 2:
        return parts[1] if MODULES[name].name == "__init__.py" else ""
    return parts[1]


def test_no_import_cycles():
    assert _cycles() == []


def test_no_private_imports_across_packages():
    bad = []
    for src, targets in GRAPH.items():
        for t in targets:
            private = any(part.startswith("_") for part in t.split(".")[2:])
            if private and _package(t) and _package(t) != _package(src):
                bad.append(f"{src} -> {t}")
    assert bad == []


def test_the_graph_is_read():
    # the checks above would pass on an empty graph: make sure they see the package's real imports
    assert len(MODULES) > 150
    assert "hai_analysis.certify.core" in GRAPH["hai_analysis.certify._two_block"]
    assert "hai_analysis.certify._two_block" in GRAPH["hai_analysis.certify._verify_general"]


def _names(path: Path) -> set[str]:
    return {n.id for n in ast.walk(ast.parse(path.read_text())) if isinstance(n, ast.Name)} | {
        n.attr for n in ast.walk(ast.parse(path.read_text())) if isinstance(n, ast.Attribute)}


def test_margins_are_recomputed_only_by_the_kernel():
    users = sorted(m for m, p in MODULES.items() if "margin_of" in _names(p) and not m.startswith(
        "hai_analysis.certify.core"))
    assert users == []


def _shift_operations(m: str, path: Path) -> set[tuple[str, str]]:
    """Every ``a >> b`` / ``a << b`` of a module (the modules of integer bit shifts are exempted by name)."""
    src = path.read_text()
    return {(m, ast.get_source_segment(src, node)) for node in ast.walk(ast.parse(src))
            if isinstance(node, ast.BinOp) and isinstance(node.op, (ast.RShift, ast.LShift))}


#: Integer bit shifts written with names on both sides (exact integer arithmetic, event codes).
BIT_SHIFT_MODULES = {"hai_analysis.certify.core._exact", "hai_analysis.simulate._exact", "hai_analysis.simulate._timers",
                     "hai_analysis.simulate._screen"}


def test_matrix_inequality_constraints_are_built_from_claims():
    found = {}
    for m, p in MODULES.items():
        if m not in BIT_SHIFT_MODULES:
            for _, text in _shift_operations(m, p):
                found.setdefault(m, set()).add(text)
    assert set(found) == SDP_WRITERS, found            # the detection sees the kernel's own ``M >> 0``
    cones = {m for m, p in MODULES.items() if re.search(r"clarabel\.\w+ConeT\(", p.read_text())}
    assert cones == CONE_WRITERS, cones
    # the methods that assemble SDPs without cvxpy read their claims through the kernel
    for m in ("hai_analysis.certify.linear._tight_sdp", "hai_analysis.certify.linear._lifted_sdp"):
        assert "conic_data" in _names(MODULES[m]), m


#: Words of the paper's example that only its own modules may use (its survivors, its run facts).
EXAMPLE_WORDS = ("survivors", "residual_band", "A_c", "q_c_converged")


def test_the_command_layer_knows_no_model():
    """Model-specific text reaches the CLI through the model's registered hooks (``summary_text``,
    ``figure_options``, ``data_settings``), never by name."""
    cli = [p for m, p in MODULES.items() if m == "hai_analysis.cli" or m.startswith("hai_analysis.cli.")]
    assert len(cli) >= 4
    found = {(p.name, w) for p in cli for w in EXAMPLE_WORDS if w in p.read_text()}
    assert found == set()


def test_the_commands_print_only_through_the_escaping_say():
    """Issue 24: every line the CLI prints goes through ``cli._common.say`` (control characters escaped), so no
    command module calls ``click.echo`` or ``print`` itself."""
    cli = {m: p for m, p in MODULES.items() if m == "hai_analysis.cli" or m.startswith("hai_analysis.cli.")}
    assert "hai_analysis.cli._common" in cli
    direct = {m for m, p in cli.items() if m != "hai_analysis.cli._common"
              and re.search(r"\bclick\.echo\(|^\s*print\(", p.read_text(), re.M)}
    assert direct == set()
    common = cli["hai_analysis.cli._common"].read_text()
    assert common.count("click.echo(") == 1           # inside say itself


def test_the_linear_family_stands_on_the_kernel_and_the_file_protocol_only():
    """``certify/linear`` (closed form, tight, lifted) imports, inside ``certify``, only the kernel and the
    certificate-file protocol: the general pipeline, small gain and two timers build on it, never the reverse."""
    allowed = ("hai_analysis.certify.core", "hai_analysis.certify.linear", "hai_analysis.certify._json_file",
               "hai_analysis.certify._schema")
    linear = [m for m in MODULES if m.startswith("hai_analysis.certify.linear")]
    assert len(linear) >= 20
    bad = {f"{m} -> {t}" for m in linear for t in GRAPH[m]
           if t.startswith("hai_analysis.certify") and not t.startswith(allowed)}
    assert bad == set()
