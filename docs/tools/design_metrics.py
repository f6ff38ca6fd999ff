"""Measure the design's boundaries and write docs/design_metrics.json (run from the checkout's root).

What it counts (docs/design.md, "Layers"), read from the sources with :mod:`ast` (nothing is imported):

* **private imports**: a name that starts with one underscore (not a dunder) taken from another project module,
  either ``from m import _x`` or ``m._x`` read off a project module imported as ``m``;
* **bare indices**: integer literals used as indices (``x[3]``, ``x[i, 4]``, ``x[-1]``; not ``x.shape[0]``) in
  compiled code, i.e. functions marked ``@jitable``/``@jit``/``@njit`` or passed to ``jit``/``njit``/
  ``register_jitable``, and every project function those call (numba compiles the callees too);
* **lines** of each module, and the largest;
* **import cycles** between modules (any import, also one inside a function, runs one way or the other), and
  **layer breaches** (:data:`FORBIDDEN`): controllers importing hydrosim; core importing outputs, the plugin or
  anything above outputs (the API, the step API, studies, validation, the environments, the command line,
  serve); outputs importing anything above it; the API, the step API and the environments importing studies, the
  command line or serve; studies importing the command line, serve or the environments.

Package code and benchmarks (``hydrosim/``, ``controllers/``, ``benchmarks/``) are counted apart from ``tests/``.
``python docs/tools/design_metrics.py`` writes the file; ``--check`` exits 1 if the file differs from what the
sources give now (tests/test_design_metrics.py runs the same comparison).
"""

from __future__ import annotations

import ast
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
OUT = ROOT / "docs" / "design_metrics.json"
PACKAGE_DIRS = ("hydrosim", "controllers", "benchmarks")
TEST_DIRS = ("tests",)
#: the calls and decorators that make a function compiled code
JIT_NAMES = {"jit", "njit", "jitable", "register_jitable"}
#: layer -> the layers it must not import (docs/design.md, "Layers": each imports only what is below it)
_ABOVE_OUTPUTS = ("hydrosim.studies", "hydrosim.cli", "hydrosim.serve", "hydrosim.envs", "hydrosim.api",
                  "hydrosim.session", "hydrosim.batch_session", "hydrosim.validation")
FORBIDDEN = {
    "controllers": ("hydrosim",),
    "hydrosim.core": ("hydrosim.outputs", "hydrosim.plugin", *_ABOVE_OUTPUTS),
    "hydrosim.outputs": _ABOVE_OUTPUTS,
    **{api: ("hydrosim.studies", "hydrosim.cli", "hydrosim.serve")
       for api in ("hydrosim.api", "hydrosim.session", "hydrosim.batch_session", "hydrosim.envs")},
    "hydrosim.studies": ("hydrosim.cli", "hydrosim.serve", "hydrosim.envs"),
}
LARGEST_TARGET = 600


def _is_private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def _within(module: str, prefix: str) -> bool:
    return module == prefix or module.startswith(prefix + ".")


class Module:
    """One source file: its name, tree and what it imports."""

    def __init__(self, name: str, path: Path):
        self.name, self.path = name, path
        self.source = path.read_text(encoding="utf-8")
        self.tree = ast.parse(self.source, str(path))
        self.lines = len(self.source.splitlines())
        self.is_package = path.name == "__init__.py"
        self.functions: dict[str, ast.FunctionDef] = {
            n.name: n for n in self.tree.body if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef))}


def collect(dirs: tuple[str, ...]) -> dict[str, Module]:
    found = {}
    for top in dirs:
        for path in sorted((ROOT / top).rglob("*.py")):
            rel = path.relative_to(ROOT).with_suffix("")
            parts = list(rel.parts)
            if parts[-1] == "__init__":
                parts.pop()
            found[".".join(parts)] = Module(".".join(parts), path)
    return found


def _base(mod: Module, node: ast.ImportFrom) -> str:
    if not node.level:
        return node.module or ""
    package = mod.name if mod.is_package else mod.name.rpartition(".")[0]
    parts = package.split(".")
    stem = ".".join(parts[: len(parts) - node.level + 1])
    return f"{stem}.{node.module}" if node.module else stem


def imports(mod: Module, known: dict[str, Module]):
    """Yield (target module, imported name or None, local alias, node) for each project import of ``mod``."""
    for node in ast.walk(mod.tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name in known:
                    yield alias.name, None, alias.asname or alias.name, node
        elif isinstance(node, ast.ImportFrom):
            base = _base(mod, node)
            for alias in node.names:
                sub = f"{base}.{alias.name}"
                if sub in known:  # ``from pkg import submodule``
                    yield sub, None, alias.asname or alias.name, node
                elif base in known:
                    yield base, alias.name, alias.asname or alias.name, node


def private_imports(mods: dict[str, Module], known: dict[str, Module]) -> list[str]:
    """Every cross-module private import of ``mods``, as ``importer: target.name`` (sorted)."""
    out = set()
    for mod in mods.values():
        aliases = {}  # local name -> project module it is bound to
        for target, name, local, _ in imports(mod, known):
            if target == mod.name:
                continue
            if name is None:
                aliases[local] = target
                if _is_private(target.rpartition(".")[2]) and not _within(target, mod.name.rpartition(".")[0]):
                    out.add(f"{mod.name}: {target}")
            elif _is_private(name):
                out.add(f"{mod.name}: {target}.{name}")
        for node in ast.walk(mod.tree):
            if isinstance(node, ast.Attribute) and _is_private(node.attr):
                chain, base = [node.attr], node.value
                while isinstance(base, ast.Attribute):
                    chain.append(base.attr)
                    base = base.value
                if isinstance(base, ast.Name) and base.id in aliases:
                    # ``import a.b`` binds ``a``: follow the attribute chain down to the module it reaches
                    target, rest = aliases[base.id], chain[::-1]
                    while rest[:-1] and f"{target}.{rest[0]}" in known:
                        target = f"{target}.{rest.pop(0)}"
                    if target != mod.name and len(rest) == 1:
                        out.add(f"{mod.name}: {target}.{rest[0]}")
    return sorted(out)


def _jit_call(node: ast.AST) -> bool:
    f = node.func if isinstance(node, ast.Call) else node
    if isinstance(f, ast.Call):  # ``numba.njit(sig)(fn)``
        return _jit_call(f)
    name = f.id if isinstance(f, ast.Name) else f.attr if isinstance(f, ast.Attribute) else ""
    return name in JIT_NAMES


def compiled_functions(mods: dict[str, Module]) -> set[tuple[str, str]]:
    """(module, function) of every compiled function: the marked ones and, transitively, what they call."""
    roots = set()
    for mod in mods.values():
        for fn in ast.walk(mod.tree):
            if isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)) and fn.name in mod.functions:
                if any(_jit_call(d) for d in fn.decorator_list):
                    roots.add((mod.name, fn.name))
        sequences = {t.id: [e.id for e in n.value.elts if isinstance(e, ast.Name)]
                     for n in mod.tree.body if isinstance(n, ast.Assign) and isinstance(n.value, (ast.Tuple, ast.List))
                     for t in n.targets if isinstance(t, ast.Name)}
        loops = {n.target.id: sequences.get(n.iter.id, []) for n in ast.walk(mod.tree)
                 if isinstance(n, ast.For) and isinstance(n.target, ast.Name) and isinstance(n.iter, ast.Name)}
        for call in ast.walk(mod.tree):
            if isinstance(call, ast.Call) and _jit_call(call) and call.args and isinstance(call.args[0], ast.Name):
                for name in [call.args[0].id, *loops.get(call.args[0].id, [])]:
                    if name in mod.functions:
                        roots.add((mod.name, name))
    bindings = {}  # module -> local name -> (module, function) or module name
    for mod in mods.values():
        local = bindings.setdefault(mod.name, {})
        for target, name, alias, _ in imports(mod, mods):
            local[alias] = (target, name) if name is not None else target
    done, todo = set(), list(roots)
    while todo:
        key = todo.pop()
        if key in done:
            continue
        done.add(key)
        mod = mods[key[0]]
        for call in ast.walk(mod.functions[key[1]]):
            if not isinstance(call, ast.Call):
                continue
            f, found = call.func, None
            if isinstance(f, ast.Name):
                if f.id in mod.functions:
                    found = (mod.name, f.id)
                elif isinstance(bindings[mod.name].get(f.id), tuple):
                    found = bindings[mod.name][f.id]
            elif isinstance(f, ast.Attribute) and isinstance(f.value, ast.Name):
                target = bindings[mod.name].get(f.value.id)
                if isinstance(target, str):
                    found = (target, f.attr)
            if found and found[0] in mods and found[1] in mods[found[0]].functions:
                todo.append(found)
    return done


def _literal_int(node: ast.AST) -> bool:
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub):
        node = node.operand
    return isinstance(node, ast.Constant) and type(node.value) is int


def bare_indices(mods: dict[str, Module]) -> dict[str, int]:
    """Integer-literal indices in compiled code, per module (modules with none are left out)."""
    counts: dict[str, int] = {}
    for module, name in sorted(compiled_functions(mods)):
        n = 0
        for node in ast.walk(mods[module].functions[name]):
            if isinstance(node, ast.Subscript) and not (isinstance(node.value, ast.Attribute)
                                                        and node.value.attr == "shape"):  # x.shape[0]: a size
                index = node.slice.elts if isinstance(node.slice, ast.Tuple) else [node.slice]
                n += sum(_literal_int(i) for i in index)
        if n:
            counts[module] = counts.get(module, 0) + n
    return counts


def _graph(mods: dict[str, Module]) -> dict[str, set[str]]:
    graph = {name: set() for name in mods}
    for mod in mods.values():
        for target, _, _, _ in imports(mod, mods):
            if target != mod.name:
                graph[mod.name].add(target)
    return graph


def cycles(mods: dict[str, Module]) -> list[list[str]]:
    """The strongly connected groups of more than one module (Tarjan), each sorted; a package's ``__init__``
    importing its own submodules (to re-export them) is not counted as a dependency of theirs on it."""
    graph = _graph(mods)
    for name, targets in graph.items():  # an edge from a module into its own package's __init__ is re-export
        graph[name] = {t for t in targets if not (mods[t].is_package and _within(name, t))}
    index, low, stack, on, groups, counter = {}, {}, [], set(), [], [0]

    def visit(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            group = []
            while True:
                w = stack.pop()
                on.discard(w)
                group.append(w)
                if w == v:
                    break
            if len(group) > 1:
                groups.append(sorted(group))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return sorted(groups)


def layer_breaches(mods: dict[str, Module]) -> list[str]:
    out = []
    for name, targets in sorted(_graph(mods).items()):
        for layer, banned in FORBIDDEN.items():
            if _within(name, layer):
                out += [f"{name} -> {t}" for t in sorted(targets) if any(_within(t, b) for b in banned)]
    return out


def measure(mods: dict[str, Module], known: dict[str, Module]) -> dict:
    lines = {name: m.lines for name, m in sorted(mods.items())}
    largest = max(lines, key=lambda n: (lines[n], n))
    private = private_imports(mods, known)
    indices = bare_indices(mods)
    return {
        "private_imports": {"count": len(private), "target": 0, "list": private},
        "bare_indices": {"count": sum(indices.values()), "by_module": indices},
        "largest_module": {"module": largest, "lines": lines[largest], "target": LARGEST_TARGET},
        "over_target": {n: v for n, v in lines.items() if v > LARGEST_TARGET},
        "cycles": cycles(mods),
        "layer_breaches": layer_breaches(mods),
        "modules": len(mods),
        "lines": lines,
    }


def metrics() -> dict:
    package, tests = collect(PACKAGE_DIRS), collect(TEST_DIRS)
    known = {**package, **tests}
    tested = measure(tests, known)
    return {"package": measure(package, known),
            "tests": {k: tested[k] for k in ("private_imports", "largest_module", "over_target", "modules")}}


def render(data: dict) -> str:
    return json.dumps(data, indent=1, sort_keys=True) + "\n"


def main(argv: list[str]) -> int:
    text = render(metrics())
    if "--check" in argv:
        if not OUT.is_file() or OUT.read_text(encoding="utf-8") != text:
            print(f"{OUT.relative_to(ROOT)} is stale: python docs/tools/design_metrics.py", file=sys.stderr)
            return 1
        return 0
    OUT.write_text(text, encoding="utf-8")
    d = json.loads(text)["package"]
    print(f"private imports {d['private_imports']['count']}, bare indices {d['bare_indices']['count']}, "
          f"largest {d['largest_module']['module']} ({d['largest_module']['lines']} lines), "
          f"cycles {len(d['cycles'])}, layer breaches {len(d['layer_breaches'])}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
