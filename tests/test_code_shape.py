"""The shape of the code: no import cycle between the modules of ``hri_envs``, ``predictors``
and ``agents`` (function-local imports included), no function over 80 code lines, and
``SystemExit`` only in the one CLI wrapper and the ``__main__`` guards."""

from __future__ import annotations

import ast
import io
import tokenize
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("hri_envs", "predictors", "agents")
MAX_LINES = 80


def _modules() -> dict[str, Path]:
    out = {}
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            parts = list(path.relative_to(ROOT).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            out[".".join(parts)] = path
    return out


def _imported(name: str, path: Path, node: ast.AST, modules: dict[str, Path]) -> set[str]:
    """The project modules one import statement names (``from x import y``: ``x.y`` when that is a
    module, else ``x``); relative imports resolved."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    if isinstance(node, ast.Import):
        targets = [alias.name for alias in node.names]
    else:
        assert isinstance(node, ast.ImportFrom)
        base = node.module or ""
        if node.level:
            anchor = package.split(".")
            anchor = anchor[: len(anchor) - node.level + 1]
            base = ".".join(anchor + ([base] if base else []))
        targets = [f"{base}.{alias.name}" if f"{base}.{alias.name}" in modules else base for alias in node.names]
    for target in targets:
        while target and target not in modules:
            target = target.rpartition(".")[0]
        if target and target != name:
            found.add(target)
    return found


def import_graph() -> dict[str, set[str]]:
    """module -> the project modules it imports anywhere in its file (``TYPE_CHECKING`` blocks
    left out: they never run)."""
    modules = _modules()
    graph: dict[str, set[str]] = {}
    for name, path in modules.items():
        tree = ast.parse(path.read_text(), str(path))
        skip: set[int] = set()
        for node in ast.walk(tree):
            if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
                skip.update(id(n) for child in node.body for n in ast.walk(child))
        edges: set[str] = set()
        for node in ast.walk(tree):
            if isinstance(node, (ast.Import, ast.ImportFrom)) and id(node) not in skip:
                edges |= _imported(name, path, node, modules)
        # a package's submodule imports its package's __init__ (Python runs it first): not an edge
        graph[name] = {e for e in edges if not name.startswith(e + ".")}
    return graph


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        stack.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                return stack[stack.index(nxt) :] + [nxt]
            if nxt not in state:
                cycle = visit(nxt)
                if cycle:
                    return cycle
        stack.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state:
            cycle = visit(node)
            if cycle:
                return cycle
    return None


def test_the_import_graph_has_no_cycle():
    graph = import_graph()
    # the walk sees function-local imports (agents.train's are inside functions) and relative ones
    assert len(graph) > 50 and "hri_envs.files" in graph["hri_envs.motion.h36m"]
    cycle = find_cycle(graph)
    assert cycle is None, " -> ".join(cycle or [])


def test_the_cycle_finder_finds_a_function_local_cycle():
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": set()}) is None


def _code_lines(source: str, node: ast.AST) -> int:
    """Lines of ``node`` holding code: not blank, not only a comment, not its docstring."""
    lines = source.splitlines()[node.lineno - 1 : node.end_lineno]
    text = "\n".join(lines)
    code: set[int] = set()
    tokens = tokenize.generate_tokens(io.StringIO(text).readline)
    try:
        for tok in tokens:
            if tok.type in (tokenize.COMMENT, tokenize.NL, tokenize.NEWLINE, tokenize.INDENT, tokenize.DEDENT):
                continue
            if tok.type == tokenize.ENDMARKER:
                break
            code.update(range(tok.start[0], tok.end[0] + 1))
    except (tokenize.TokenError, IndentationError):  # a method's text alone: dedent problems at the end
        pass
    body = getattr(node, "body", [])
    if body and isinstance(body[0], ast.Expr) and isinstance(getattr(body[0], "value", None), ast.Constant):
        doc = body[0]
        code -= set(range(doc.lineno - node.lineno + 1, doc.end_lineno - node.lineno + 2))
    return len(code)


def long_functions(limit: int = MAX_LINES) -> list[str]:
    found = []
    for path in _modules().values():
        source = path.read_text()
        for node in ast.walk(ast.parse(source)):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                n = _code_lines(source, node)
                if n > limit:
                    found.append(f"{path.relative_to(ROOT)}:{node.lineno} {node.name} ({n} code lines)")
    return found


def test_no_function_is_over_80_code_lines():
    assert long_functions() == []


def test_the_line_counter_counts_code_not_docstrings_or_comments():
    source = 'def f():\n    """Doc\n    more."""\n    # a comment\n\n    x = 1\n    return (x +\n            2)\n'
    node = ast.parse(source).body[0]
    assert _code_lines(source, node) == 4  # def, x = 1, and the two lines of the return


def test_system_exit_only_in_the_cli_wrapper_and_main_guards():
    wrapper = ROOT / "predictors" / "cli.py"
    found = []
    for path in _modules().values():
        tree = ast.parse(path.read_text())
        guarded: set[int] = set()
        for node in tree.body:
            if isinstance(node, ast.If) and "__main__" in ast.unparse(node.test):
                guarded.update(id(n) for n in ast.walk(node))
        for node in ast.walk(tree):
            if isinstance(node, ast.Name) and node.id == "SystemExit" and id(node) not in guarded:
                if path != wrapper:
                    found.append(f"{path.relative_to(ROOT)}:{node.lineno}")
    assert found == []


def test_every_command_line_shows_its_defaults_in_help():
    import argparse
    import importlib

    for module, builder in (
        ("agents.train", "build_parser"),
        ("agents.evaluate", "build_parser"),
        ("agents.demonstrate", "build_parser"),
        ("predictors.train", "_parser"),
        ("predictors.evaluate", "_parser"),
        ("predictors.plot", "_parser"),
    ):
        parser = getattr(importlib.import_module(module), builder)()
        assert issubclass(parser.formatter_class, argparse.ArgumentDefaultsHelpFormatter), module
        text = parser.format_help()
        assert "(default: " in text, module
        assert "(default: None)" not in text, module  # a None default is said in the option's own words
