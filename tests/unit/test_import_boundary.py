"""The library never imports prefect or hydra, and only bigrasp.tracking imports mlflow."""
import ast
from pathlib import Path

SRC = Path(__file__).resolve().parents[2] / "src" / "bigrasp"
EDGE = {"cli.py"}  # the command is the application's edge (imports lazily, inside commands)


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module.split(".")[0])
    return names


def test_library_never_imports_prefect_or_hydra():
    offenders = {}
    for f in SRC.rglob("*.py"):
        if f.name in EDGE and f.parent == SRC:
            continue
        bad = _imports(f) & {"prefect", "hydra", "omegaconf"}
        if bad:
            offenders[str(f.relative_to(SRC))] = bad
    assert offenders == {}


def test_only_tracking_imports_mlflow():
    users = [str(f.relative_to(SRC)) for f in SRC.rglob("*.py") if "mlflow" in _imports(f)]
    assert users == ["tracking.py"]
