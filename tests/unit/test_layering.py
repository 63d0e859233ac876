"""The house's layering (docs/architecture.md, "Layout"): no import cycle between the
package's subpackages, counting every import statement, lazy ones included; and the two
registries of kinds (what a file holds, what a kind does) name the same kinds."""

import ast
from pathlib import Path

import platoonlab
from platoonlab.kinds import REGISTRY
from platoonlab.scenario.kinds import KIND_NAMES

ROOT = Path(platoonlab.__file__).parent


def _unit(path: Path) -> str:
    first = path.relative_to(ROOT).parts[0]
    return first.removesuffix(".py")


def _imports() -> dict[str, set[str]]:
    graph: dict[str, set[str]] = {}
    for path in ROOT.rglob("*.py"):
        src, parts = _unit(path), list(path.relative_to(ROOT).with_suffix("").parts)
        graph.setdefault(src, set())
        package = parts if parts[-1] == "__init__" else parts[:-1]
        package = [p for p in package if p != "__init__"]
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.ImportFrom) and node.level:
                base = package[:len(package) - node.level + 1]
                target = base + (node.module.split(".") if node.module else [])
            elif isinstance(node, ast.ImportFrom) and (node.module or "").startswith("platoonlab."):
                target = node.module.split(".")[1:]
            elif isinstance(node, ast.Import):
                target = next((a.name.split(".")[1:] for a in node.names if a.name.startswith("platoonlab.")), [])
            else:
                continue
            if target and target[0] != src and ((ROOT / target[0]).is_dir() or (ROOT / f"{target[0]}.py").is_file()):
                graph.setdefault(src, set()).add(target[0])
    return graph


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    state: dict[str, int] = {}  # 1 on the path, 2 done

    def visit(node, path):
        state[node] = 1
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                return path[path.index(nxt):] + [nxt] if nxt in path else [node, nxt]
            if nxt not in state and (found := visit(nxt, path + [nxt])):
                return found
        state[node] = 2
        return None

    for start in sorted(graph):
        if start not in state and (found := visit(start, [start])):
            return found
    return None


def test_no_import_cycle_between_subpackages():
    graph = _imports()
    assert {"core", "engine", "scenario", "run"} <= set(graph)  # the walk found the package
    assert _cycle(graph) is None, " -> ".join(_cycle(graph))


def test_the_finder_finds_a_cycle():
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert _cycle({"a": {"b"}, "b": set()}) is None


def test_core_imports_no_other_subpackage():
    assert _imports().get("core", set()) == set()


def test_both_registries_of_kinds_name_the_same_kinds():
    assert tuple(REGISTRY) == KIND_NAMES
