"""Print suturecli's package graph and check that its layers only point down.

    python tools/package_graph.py            # layers, modules per package, longest module, package edges
    python tools/package_graph.py --check    # exit 1 on an upward or same-layer import, or an import cycle

Every import counts, the lazy ones inside functions included. A package may import only packages of lower
layers (and its own modules); the root modules `errors` (bottom) and `cli` (top) have layers of their own.
"""

from __future__ import annotations

import argparse
import ast
import sys
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1] / "suturecli"
# Bottom to top. Same-layer packages may not import each other.
LAYERS: list[tuple[str, ...]] = [
    ("__init__", "errors"),
    ("files",),
    ("spec",),
    ("model",),
    ("planning",),
    ("analysis",),
    ("sim", "hardware"),
    ("emulator", "calibration", "commissioning"),
    ("figures", "replay"),
    ("reports",),
    ("workflows",),
    ("batch",),
    ("ports", "robust"),
    ("commands",),
    ("cli",),
    ("__main__",),
]
RANK = {pkg: i for i, layer in enumerate(LAYERS) for pkg in layer}


def modules() -> dict[str, Path]:
    """Dotted module name -> file, for every module of the package."""
    out = {}
    for path in sorted(ROOT.rglob("*.py")):
        parts = ("suturecli",) + path.relative_to(ROOT).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        out[name] = path
    return out


def _target(module: str, is_pkg: bool, node: ast.ImportFrom) -> str:
    if not node.level:
        return node.module or ""
    base = module.split(".") if is_pkg else module.split(".")[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def imports(mods: dict[str, Path]) -> dict[str, set[str]]:
    """Module -> the project modules it imports (at module level or inside functions)."""
    graph: dict[str, set[str]] = {}
    for name, path in mods.items():
        deps: set[str] = set()
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                deps.update(a.name for a in node.names if a.name in mods)
            elif isinstance(node, ast.ImportFrom):
                target = _target(name, path.name == "__init__.py", node)
                if target in mods:
                    deps.add(target)
                deps.update(f"{target}.{a.name}" for a in node.names if f"{target}.{a.name}" in mods)
        graph[name] = deps - {name}
    return graph


def package(module: str) -> str:
    """The top-level package (or root module) a module belongs to."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "__init__"


def problems(graph: dict[str, set[str]]) -> list[str]:
    """Upward or same-layer imports between packages, unknown packages, and import cycles."""
    out = []
    for mod, deps in sorted(graph.items()):
        src = package(mod)
        if src not in RANK:
            out.append(f"{mod}: package '{src}' has no layer")
            continue
        for dep in sorted(deps):
            dst = package(dep)
            if dst != src and dst in RANK and RANK[dst] >= RANK[src]:
                out.append(f"{mod} -> {dep}: '{src}' (layer {RANK[src]}) may not import '{dst}' (layer {RANK[dst]})")
    out += [f"import cycle: {' -> '.join(c)}" for c in cycles(graph)]
    return out


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """One cycle per strongly connected component of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(graph.get(v, ())):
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
                found.append(sorted(comp))

    sys.setrecursionlimit(10_000)
    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def report(mods: dict[str, Path], graph: dict[str, set[str]]) -> str:
    lines_of = {m: len(p.read_text(encoding="utf-8").splitlines()) for m, p in mods.items()}
    per_pkg: dict[str, list[str]] = defaultdict(list)
    for m in mods:
        per_pkg[package(m)].append(m)
    edges: dict[str, set[str]] = defaultdict(set)
    for m, deps in graph.items():
        edges[package(m)].update(package(d) for d in deps if package(d) != package(m))
    out = ["layer  package        modules  longest module (lines)            imports"]
    for i, layer in enumerate(LAYERS):
        for pkg in layer:
            if pkg not in per_pkg:
                continue
            longest = max(per_pkg[pkg], key=lambda m: lines_of[m])
            out.append(f"{i:>5}  {pkg:<13} {len(per_pkg[pkg]):>8}  {longest.split('.', 1)[-1]:<28} {lines_of[longest]:>4}"
                       f"   {', '.join(sorted(edges[pkg], key=lambda p: -RANK.get(p, -1))) or '-'}")
    top = max(mods, key=lambda m: lines_of[m])
    out.append(f"{len(mods)} modules; the longest: {top} ({lines_of[top]} lines)")
    return "\n".join(out)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="exit 1 when a layer rule is broken")
    args = parser.parse_args()
    mods = modules()
    graph = imports(mods)
    print(report(mods, graph))
    found = problems(graph)
    for p in found:
        print("problem:", p)
    if not found:
        print("layers: every import points down; no import cycle")
    return 1 if (args.check and found) else 0


if __name__ == "__main__":
    raise SystemExit(main())
