"""Library modules log (``logging.getLogger(__name__)``); only the command lines print.

Read from the source with ``ast``: a call of the builtin ``print`` anywhere but in a
command line is a library printing behind its caller's back (an application decides what
it shows by configuring the handlers; ``gpmform plan`` attaches its own to ``gpmform.ocp``).
"""

from __future__ import annotations

import ast
from pathlib import Path

SRC = Path(__file__).parents[1] / "src" / "gpmform"
#: the modules whose output is their user's answer
COMMAND_LINES = {"cli.py", "examples/__main__.py"}


def _prints(tree: ast.AST) -> list[int]:
    return [
        node.lineno
        for node in ast.walk(tree)
        if isinstance(node, ast.Call)
        and isinstance(node.func, ast.Name)
        and node.func.id == "print"
    ]


def test_only_the_command_lines_print():
    found = []
    for path in sorted(SRC.rglob("*.py")):
        rel = path.relative_to(SRC).as_posix()
        if rel in COMMAND_LINES:
            continue
        found += [f"src/gpmform/{rel}:{n}" for n in _prints(ast.parse(path.read_text("utf-8")))]
    assert not found, "library modules print (log instead): " + ", ".join(found)


def test_the_check_sees_a_print():
    assert _prints(ast.parse("def f():\n    print('x')\n")) == [2]
    assert _prints(ast.parse("text = 'print(1)'\nlog.info('print')\n")) == []
