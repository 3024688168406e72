"""No import circles: within one Rust crate or the Python package, no two
modules import each other, directly or through others (issue 37).

A short script reads the `crate::` paths of each crate's modules (one file
is one module; comments are skipped, a name the crate root or a `mod.rs`
re-exports is followed to the module that defines it) and the import lines
of the Python package (`ast`, imports inside functions too), and looks for
strongly connected components of more than one module (Tarjan).

`ACYCLIC` lists what must stay acyclic. A crate or package joins it once its
circles are gone (the rig and sysid crates and the Python package are being
untangled; their engineers add them here): `test_report_of_the_others` only
prints the circles of the rest.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

#: Rust crates (their `src/`) and Python packages that must have no import circle.
ACYCLIC = ["env-core", "baselines", "py-bindings", "cartpend", "sysid", "rig"]
#: Everything the script can read: the crates, and the Python package.
ALL = {
    "env-core": ("rust", ROOT / "env-core" / "src"),
    "baselines": ("rust", ROOT / "baselines" / "src"),
    "py-bindings": ("rust", ROOT / "py-bindings" / "src"),
    "rig": ("rust", ROOT / "rig" / "src"),
    "sysid": ("rust", ROOT / "sysid" / "src"),
    "cartpend": ("python", ROOT / "py-bindings" / "python" / "cartpend"),
}

_COMMENT = re.compile(r"//.*?$|/\*.*?\*/", re.S | re.M)
_CRATE_PATH = re.compile(r"\bcrate((?:::\w+)+)")
_USE_GROUP = re.compile(r"\buse\s+crate::([\w:]*)\{([^;]*)\}", re.S)
_SUPER_PATH = re.compile(r"^\s*(?:pub(?:\([\w:]+\))?\s+)?use\s+super::(\w+)", re.M)
_PUB_USE = re.compile(r"\bpub\s+use\s+(?:self::|crate::)?([\w:]*?)(\w+)::\{?([\w\s,]*)\}?\s*;")


def _rust_modules(src: Path) -> dict[str, Path]:
    """Module path (`a::b`, "" for the root) -> file, for one crate's `src/`
    (binaries, `main.rs` and `bin/`, are crates of their own)."""
    mods = {}
    for f in sorted(src.rglob("*.rs")):
        rel = f.relative_to(src)
        if rel.parts[0] == "bin" or rel.name == "main.rs":
            continue
        parts = list(rel.with_suffix("").parts)
        if parts[-1] in ("mod", "lib"):
            parts = parts[:-1]
        mods["::".join(parts)] = f
    return mods


def _reexports(mods: dict[str, Path]) -> dict[str, str]:
    """`module::Name` -> the module that defines `Name`, for the crate root's
    and each `mod.rs`'s `pub use child::Name` lines."""
    out = {}
    for mod, f in mods.items():
        text = _COMMENT.sub("", f.read_text())
        for prefix, last, names in _PUB_USE.findall(text):
            path = (prefix + last).strip(":")
            target = _longest_module(mods, [*filter(None, mod.split("::")), *path.split("::")]) or _longest_module(
                mods, path.split("::")
            )
            for name in re.findall(r"\w+", names) or [last]:
                if target is not None:
                    out[f"{mod}::{name}".lstrip(":")] = target
    return out


def _longest_module(mods: dict[str, Path], parts: list[str]) -> str | None:
    for k in range(len(parts), 0, -1):
        key = "::".join(parts[:k])
        if key in mods:
            return key
    return None


def _resolve(mods: dict[str, Path], reexp: dict[str, str], parts: list[str]) -> str | None:
    mod = _longest_module(mods, parts) or ""
    rest = parts[len(mod.split("::")) if mod else 0:]
    if rest and f"{mod}::{rest[0]}".lstrip(":") in reexp:
        return reexp[f"{mod}::{rest[0]}".lstrip(":")]
    return mod


def rust_graph(src: Path) -> dict[str, dict[str, int]]:
    """module -> {module it names: line of the first mention}. The crate root
    is left out: it declares every module, so it would close every circle."""
    mods = _rust_modules(src)
    reexp = _reexports(mods)
    graph: dict[str, dict[str, int]] = {m: {} for m in mods if m}
    for mod, f in mods.items():
        if not mod:
            continue
        text = _COMMENT.sub(lambda m: "\n" * m.group(0).count("\n"), f.read_text())
        found = [(m.start(), m.group(1).strip(":").split("::")) for m in _CRATE_PATH.finditer(text)]
        for g in _USE_GROUP.finditer(text):
            base = [p for p in g.group(1).split("::") if p]
            for item in g.group(2).split(","):
                item = item.strip().split(" as ")[0].strip()
                if item and item != "self":
                    found.append((g.start(), base + [p for p in item.split("::") if p and p != "{"]))
                elif item == "self":
                    found.append((g.start(), base))
        parent = mod.split("::")[:-1]
        if parent:  # `use super::x` in a file of a directory: a sibling, or the parent's re-export
            found += [(m.start(), parent + [m.group(1)]) for m in _SUPER_PATH.finditer(text)]
        for pos, parts in found:
            target = _resolve(mods, reexp, [p for p in parts if p])
            if target and target != mod:
                graph[mod].setdefault(target, text.count("\n", 0, pos) + 1)
    return graph


def python_graph(pkg: Path) -> dict[str, dict[str, int]]:
    """module (`cartpend.x`) -> {module it imports: line}, imports inside
    functions too. `from cartpend import x` names the submodule `x` when
    there is one, else the package's `__init__`."""
    name = pkg.name
    mods = {}
    # a `.pyi` stub stands for an extension module (`_core`): a module with no imports
    for f in sorted([*pkg.rglob("*.py"), *pkg.rglob("*.pyi")]):
        parts = [name, *f.relative_to(pkg).with_suffix("").parts]
        if parts[-1] == "__init__":
            parts = parts[:-1]
        mods[".".join(parts)] = f
    graph: dict[str, dict[str, int]] = {m: {} for m in mods}
    for mod, f in mods.items():
        is_pkg = f.name == "__init__.py"
        if f.suffix == ".pyi":
            continue
        for node in ast.walk(ast.parse(f.read_text(), str(f))):
            targets = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    anchor = mod.split(".") if is_pkg else mod.split(".")[:-1]
                    anchor = anchor[: len(anchor) - node.level + 1]
                    base = ".".join(anchor + ([base] if base else []))
                targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in mods else base for a in node.names]
            for t in targets:
                while t and t not in mods and "." in t:
                    t = t.rsplit(".", 1)[0]
                if t in mods and t != mod:
                    graph[mod].setdefault(t, node.lineno)
    return graph


def circles(graph: dict[str, dict[str, int]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph.get(v, {}):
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

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def graph_of(name: str) -> dict[str, dict[str, int]]:
    kind, path = ALL[name]
    return rust_graph(path) if kind == "rust" else python_graph(path)


def describe(graph: dict[str, dict[str, int]], comp: list[str]) -> str:
    """A circle as its edges inside the component, `a -> b (line n)`."""
    inside = set(comp)
    edges = [f"{a} -> {b} (line {n})" for a in comp for b, n in graph[a].items() if b in inside]
    return f"circle of {len(comp)}: " + "; ".join(edges)


@pytest.mark.parametrize("name", ACYCLIC)
def test_no_import_circle(name):
    g = graph_of(name)
    assert len(g) > 1, f"{name}: no modules found under {ALL[name][1]}"
    found = circles(g)
    assert not found, f"{name}: " + "\n".join(describe(g, c) for c in found)


#: (crate, modules, modules they must not reach, directly or through others): the layers
#: docs/architecture.md draws. The physics engine knows nothing of what a policy sees or of
#: the task: observers are fed by the task layer with the readings the engine writes.
BELOW = [
    ("env-core", ["sim", "lanes", "batch"], ["observation", "estimator", "task", "options", "task_batch"]),
    ("env-core", ["observation", "estimator"], ["sim", "lanes", "batch", "task", "options", "task_batch"]),
]


def reaches(graph: dict[str, dict[str, int]], start: str) -> set[str]:
    seen, todo = set(), [start]
    while todo:
        for w in graph.get(todo.pop(), {}):
            if w not in seen:
                seen.add(w)
                todo.append(w)
    return seen


@pytest.mark.parametrize("name, lower, upper", BELOW)
def test_a_lower_layer_reaches_no_upper_one(name, lower, upper):
    g = graph_of(name)
    for m in lower:
        assert m in g, f"{name}: no module {m}"
        bad = sorted(reaches(g, m) & set(upper))
        assert not bad, f"{name}: {m} reaches {bad}, a layer above it"


def test_report_of_the_others(capsys):
    """The crates and packages not yet in ACYCLIC: their circles, printed (no assertion on them)."""
    for name in sorted(set(ALL) - set(ACYCLIC)):
        g = graph_of(name)
        with capsys.disabled():
            for c in circles(g):
                print(f"\n[not yet acyclic] {name}: {describe(g, c)}")


def test_the_script_finds_circles(tmp_path):
    """The reader and the search on small crates and packages written here, so
    that a broken regex cannot pass the real test by finding nothing."""
    src = tmp_path / "src"
    (src / "host").mkdir(parents=True)
    (src / "lib.rs").write_text("pub mod a;\npub mod b;\npub mod c;\npub mod host;\npub use c::Thing;\n")
    (src / "a.rs").write_text("use crate::{b::X, c};\n// use crate::host::Y; (a comment: not an import)\n")
    (src / "b.rs").write_text("pub struct X;\nfn f() -> crate::Thing { todo!() }\n")
    (src / "c.rs").write_text("pub struct Thing;\n/* crate::a::nothing */\n")
    (src / "host" / "mod.rs").write_text("mod config;\npub use config::Config;\n")
    (src / "host" / "config.rs").write_text("use super::Config as _;\nuse crate::a;\n")
    g = rust_graph(src)
    assert g["a"] == {"b": 1, "c": 1}
    assert g["b"] == {"c": 2}, "crate::Thing is c's, through the root's pub use"
    assert g["host::config"] == {"a": 2}, "super::Config resolves to host::config itself"
    assert circles(g) == []
    assert reaches(g, "a") == {"b", "c"} and reaches(g, "c") == set()
    (src / "c.rs").write_text("pub struct Thing;\nuse crate::a;\n")
    assert circles(rust_graph(src)) == [["a", "b", "c"]]

    pkg = tmp_path / "pkg"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text("from pkg import x\n")
    (pkg / "x.py").write_text("def f():\n    from pkg.sub import y\n")
    (pkg / "sub" / "__init__.py").write_text("")
    (pkg / "sub" / "y.py").write_text("from .. import z\n")
    (pkg / "z.py").write_text("import os\nfrom pkg import _ext\n")
    (pkg / "_ext.pyi").write_text("from pkg import x\n")
    g = python_graph(pkg)
    assert g["pkg.x"] == {"pkg.sub.y": 2} and g["pkg.sub.y"] == {"pkg.z": 1}
    assert g["pkg.z"] == {"pkg._ext": 2} and g["pkg._ext"] == {}, "an extension's stub imports nothing"
    assert circles(g) == []
    (pkg / "z.py").write_text("import pkg.x\n")
    assert circles(python_graph(pkg)) == [["pkg.sub.y", "pkg.x", "pkg.z"]]


def layers(graph: dict[str, dict[str, int]]) -> dict[int, list[str]]:
    """Modules by height: 0 imports no module of its crate, k imports one of height k - 1 at most
    (a circle's modules share the height of the circle)."""
    height: dict[str, int] = {}

    def h(v: str, path: frozenset) -> int:
        if v not in height:
            height[v] = max((1 + h(w, path | {v}) for w in graph[v] if w not in path), default=0)
        return height[v]

    out: dict[int, list[str]] = {}
    for v in sorted(graph):
        out.setdefault(h(v, frozenset()), []).append(v)
    return out


if __name__ == "__main__":
    # `python tests/test_layers.py`: each crate's and the package's modules by layer, top first,
    # and the circles left (docs/architecture.md draws these layers).
    for name in ALL:
        g = graph_of(name)
        print(name)
        for k, mods in sorted(layers(g).items(), reverse=True):
            print(f"  {k:2d}  {', '.join(mods)}")
        for c in circles(g):
            print(f"  {describe(g, c)}")
