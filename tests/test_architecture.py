"""The package structure: no import cycle between einet's packages, and no pointer outside the repository."""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "src" / "einet"


def package_imports() -> dict[str, set[str]]:
    """einet sub-package -> the other sub-packages it imports (relative and absolute imports alike)."""
    edges: dict[str, set[str]] = {}
    for path in PACKAGE.rglob("*.py"):
        parts = path.relative_to(PACKAGE).parts
        if len(parts) == 1:
            continue  # einet/__init__.py, __main__.py, errors.py: the top, not a package
        here = parts[0]
        for node in ast.walk(ast.parse(path.read_text())):
            targets = []
            if isinstance(node, ast.ImportFrom) and node.level:
                base = list(parts[:-1])[: len(parts) - node.level]
                targets = [(base + (node.module or "").split("."))[0:1]]
                if not node.module and len(base) == 0:
                    targets = [[alias.name] for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and (node.module or "").startswith("einet."):
                targets = [node.module.split(".")[1:2]]
            elif isinstance(node, ast.Import):
                targets = [a.name.split(".")[1:2] for a in node.names if a.name.startswith("einet.")]
            for t in targets:
                if t and t[0] and t[0] != here and (PACKAGE / t[0]).is_dir():
                    edges.setdefault(here, set()).add(t[0])
    return edges


def test_the_package_import_graph_has_no_cycle():
    edges = package_imports()
    assert edges["preprocess"] >= {"geometry", "nuscenes"}  # the scan sees real imports
    state: dict[str, str] = {}

    def visit(node, path):
        state[node] = "open"
        for nxt in sorted(edges.get(node, ())):
            if state.get(nxt) == "open":
                raise AssertionError("import cycle: " + " -> ".join(path[path.index(nxt):] + [nxt]))
            if nxt not in state:
                visit(nxt, path + [nxt])
        state[node] = "done"

    for node in sorted(edges):
        if node not in state:
            visit(node, [node])


def test_no_file_points_outside_the_repository():
    """A user who clones the repository has only the repository: nothing may point to the folder beside it."""
    marker = "/".join(["..", "shared"])  # spelt apart, so that this file does not match itself
    offenders = [str(p.relative_to(ROOT)) for p in ROOT.rglob("*")
                 if p.is_file() and p.suffix in {".py", ".md", ".toml", ".cfg", ".txt", ".yaml", ".yml"}
                 and ".venv" not in p.parts and ".git" not in p.parts and "egg-info" not in str(p)
                 and marker in p.read_text(errors="ignore")]
    assert not offenders, offenders
