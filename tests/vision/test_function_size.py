"""Every function in swpd/vision/ short enough to read at once (issue 16's rule: ~80 lines,
cyclomatic complexity ~20), counted here the way McCabe counts decisions."""

import ast
from pathlib import Path

VISION = Path(__file__).resolve().parents[2] / "swpd" / "vision"
MAX_LINES = 80
MAX_COMPLEXITY = 20


def _complexity(fn: ast.AST) -> int:
    """1 + the decisions in ``fn``'s own body (nested functions and classes count on their own)."""
    count = 1
    todo = list(ast.iter_child_nodes(fn))
    while todo:
        node = todo.pop()
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda, ast.ClassDef)):
            continue
        if isinstance(node, (ast.If, ast.IfExp, ast.For, ast.AsyncFor, ast.While, ast.ExceptHandler, ast.Assert)):
            count += 1
        elif isinstance(node, ast.BoolOp):
            count += len(node.values) - 1
        elif isinstance(node, ast.comprehension):
            count += 1 + len(node.ifs)
        todo.extend(ast.iter_child_nodes(node))
    return count


def _functions():
    for path in sorted(VISION.glob("*.py")):
        tree = ast.parse(path.read_text(), str(path))
        for node in ast.walk(tree):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                yield f"{path.name}:{node.lineno} {node.name}", node


def test_the_counter_counts_decisions():
    src = "def f(a, b):\n    if a and b:\n        return [x for x in a if x]\n    while b:\n        b -= 1\n"
    fn = ast.parse(src).body[0]
    assert _complexity(fn) == 1 + 1 + 1 + 2 + 1


def test_every_vision_function_is_short():
    long = [f"{name}: {node.end_lineno - node.lineno + 1} lines" for name, node in _functions()
            if node.end_lineno - node.lineno + 1 > MAX_LINES]
    complex_ = [f"{name}: complexity {_complexity(node)}" for name, node in _functions()
                if _complexity(node) > MAX_COMPLEXITY]
    assert not long and not complex_, long + complex_
