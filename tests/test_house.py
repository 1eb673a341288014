"""House rules that the structure keeps: modules stay small, public functions take few
parameters (a config object or dataclass carries the rest), every module says its one job in
its first docstring line, and nothing refers to documents outside the repository."""

import ast
import re
from pathlib import Path

import tqpipe

SRC = Path(tqpipe.__file__).parent
ROOT = Path(__file__).resolve().parents[1]
MAX_LINES = 500
MAX_PARAMETERS = 8
#: lines of a function a reader holds on one screen (numba kernels, written out for speed, aside)
MAX_FUNCTION_LINES = 100
#: modules directly in src/tqpipe: the base and the command line; every other layer is a folder
MAX_TOP_MODULES = 12


def _modules(root: Path = SRC) -> list[Path]:
    return sorted(root.rglob("*.py"))


def long_modules(root: Path = SRC) -> list[str]:
    return [f"{p.relative_to(root)}: {n}" for p in _modules(root)
            if (n := len(p.read_text().splitlines())) > MAX_LINES]


def wide_functions(root: Path = SRC) -> list[str]:
    """Public functions and methods with more than MAX_PARAMETERS parameters (self excluded)."""
    out = []
    for path in _modules(root):
        for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and not node.name.startswith("_"):
                a = node.args
                names = [x.arg for x in a.posonlyargs + a.args + a.kwonlyargs]
                if names and names[0] in ("self", "cls"):
                    names = names[1:]
                if len(names) > MAX_PARAMETERS:
                    out.append(f"{path.relative_to(root)}:{node.lineno} {node.name} ({len(names)})")
    return out


def _numba_kernel(node: ast.FunctionDef) -> bool:
    return any("jit" in ast.unparse(d) for d in node.decorator_list)


def long_functions(root: Path = SRC) -> list[str]:
    """Functions and methods longer than MAX_FUNCTION_LINES, numba kernels excluded."""
    out = []
    for path in _modules(root):
        for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and not _numba_kernel(node):
                length = node.end_lineno - node.lineno + 1
                if length > MAX_FUNCTION_LINES:
                    out.append(f"{path.relative_to(root)}:{node.lineno} {node.name} ({length} lines)")
    return out


def test_no_function_is_longer_than_a_screen():
    assert long_functions() == []


def test_the_layers_are_folders_and_few_modules_stay_at_the_top():
    top = sorted(p.name for p in SRC.glob("*.py"))
    assert len(top) <= MAX_TOP_MODULES, top
    for layer in ("dag", "stages", "study", "estimation", "physics", "tdi", "plots", "interop", "testing"):
        assert (SRC / layer / "__init__.py").is_file(), layer


def test_no_module_exceeds_the_line_limit():
    assert long_modules() == []


def test_no_public_function_takes_more_than_eight_parameters():
    assert wide_functions() == []


def test_the_scans_find_what_they_look_for(tmp_path):
    (tmp_path / "wide.py").write_text("def f(a, b, c, d, e, g, h, i, j):\n    pass\n"
                                      "class K:\n    def m(self, a, b, c, d, e, g, h, i):\n        pass\n")
    (tmp_path / "long.py").write_text("x = 1\n" * (MAX_LINES + 1))
    (tmp_path / "tall.py").write_text("def g():\n" + "    x = 1\n" * MAX_FUNCTION_LINES
                                      + "@numba.njit\ndef kernel():\n" + "    x = 1\n" * MAX_FUNCTION_LINES)
    assert long_functions(tmp_path) == [f"tall.py:1 g ({MAX_FUNCTION_LINES + 1} lines)"]
    assert wide_functions(tmp_path) == ["wide.py:1 f (9)"]
    assert long_modules(tmp_path) == [f"long.py: {MAX_LINES + 1}"]


def test_every_module_states_its_job_in_its_first_docstring_line():
    missing = []
    for path in _modules():
        doc = ast.get_docstring(ast.parse(path.read_text()))
        if not doc or not doc.splitlines()[0].strip():
            missing.append(str(path.relative_to(SRC)))
    assert missing == []


def test_nothing_refers_to_documents_outside_the_repository():
    pattern = re.compile(r"DESIGN|CLOCK\.md|shared/|issue [0-9]")
    hits = []
    for top in ("src", "workflow", "config", "docs"):
        for path in sorted((ROOT / top).rglob("*")):
            if path.is_file() and path.suffix in {".py", ".smk", ".yaml", ".yml", ".md", ".json", ""}:
                for k, line in enumerate(path.read_text(errors="replace").splitlines(), 1):
                    if pattern.search(line):
                        hits.append(f"{path.relative_to(ROOT)}:{k}")
    for k, line in enumerate((ROOT / "README.md").read_text().splitlines(), 1):
        if pattern.search(line):
            hits.append(f"README.md:{k}")
    assert hits == []
