"""The layers import one way: the library (``src/bigrasp``) <- the Prefect tasks (``tasks/``, installed
as ``bigrasp.tasks``) <- the flows (``flows/``, ``bigrasp.flows``) <- the command (``bigrasp.flows.cli``).

No module imports a layer above its own, at module level or inside a function, and no exemption.
The library never imports prefect, hydra or omegaconf, nor reads the configuration package
(``bigrasp.conf``): it takes plain dicts and dataclasses. Only the flows touch Hydra, and only
``bigrasp.tracking`` imports mlflow. Nothing imports the old top-level names ``flows`` and ``tasks``
(a checkout on ``sys.path`` would hide that they are not installed)."""
import ast
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
LAYERS = {"bigrasp": REPO / "src" / "bigrasp", "bigrasp.tasks": REPO / "tasks", "bigrasp.flows": REPO / "flows"}
SRC = LAYERS["bigrasp"]
CLI = "bigrasp.flows.cli"
OLD_TOP_LEVEL = ("flows", "tasks")


def _module_name(path: Path) -> str:
    """The dotted name ``path`` is installed under (``flows/cli.py`` -> ``bigrasp.flows.cli``); a
    file outside the layers (a test) by its place in the checkout."""
    for package, folder in LAYERS.items():
        if path.is_relative_to(folder):
            parts = path.relative_to(folder).with_suffix("").parts
            return ".".join((package, *parts)).removesuffix(".__init__")
    return ".".join(path.relative_to(REPO).with_suffix("").parts).removesuffix(".__init__")


def _package(path: Path) -> str:
    name = _module_name(path)
    return name if path.name == "__init__.py" else name.rsplit(".", 1)[0]


def _imports(path: Path) -> set[str]:
    """Every module ``path`` imports, anywhere in it (``ast.walk`` sees function bodies): the dotted
    names of ``import a.b``, of ``from a import b`` both ``a`` and ``a.b`` (``b`` may be a module),
    relative imports resolved as installed, and the constant names given to ``import_module``."""
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = _package(path).split(".")
                base = ".".join([*parts[: len(parts) - node.level + 1], *([base] if base else [])])
            names.add(base)
            names |= {f"{base}.{a.name}" for a in node.names}
        elif (isinstance(node, ast.Call) and getattr(node.func, "attr", getattr(node.func, "id", None)) == "import_module"
              and node.args and isinstance(node.args[0], ast.Constant) and isinstance(node.args[0].value, str)):
            names.add(node.args[0].value)
    return names


def _under(name: str, packages) -> bool:
    return any(name == p or name.startswith(p + ".") for p in packages)


def _files(layer: str) -> list[Path]:
    return sorted(LAYERS[layer].rglob("*.py"))


def _offenders(files, forbidden) -> dict[str, list[str]]:
    found = {}
    for f in files:
        bad = sorted(n for n in _imports(f) if _under(n, forbidden))
        if bad:
            found[_module_name(f)] = bad
    return found


def test_module_names_and_relative_imports_resolve_as_installed():
    assert _module_name(REPO / "flows" / "cli.py") == CLI
    assert _module_name(REPO / "tasks" / "__init__.py") == "bigrasp.tasks"
    assert _module_name(SRC / "grasp" / "study.py") == "bigrasp.grasp.study"
    assert {"bigrasp.flows.retrain", "bigrasp.flows.retrain.retrain_flow"} <= _imports(REPO / "flows" / "serve.py")
    assert "bigrasp.tasks.caching" in _imports(REPO / "tasks" / "grasping.py")


def test_the_library_never_imports_a_layer_above_it_nor_prefect_or_hydra():
    forbidden = ("bigrasp.tasks", "bigrasp.flows", "bigrasp.conf", "prefect", "hydra", "omegaconf", *OLD_TOP_LEVEL)
    assert _offenders(_files("bigrasp"), forbidden) == {}


def test_tasks_never_import_the_flows_or_the_command_nor_hydra():
    assert _offenders(_files("bigrasp.tasks"), ("bigrasp.flows", "hydra", "omegaconf", *OLD_TOP_LEVEL)) == {}


def test_flows_never_import_the_command():
    flows = [f for f in _files("bigrasp.flows") if _module_name(f) != CLI]
    assert flows and _offenders(flows, (CLI, *OLD_TOP_LEVEL)) == {}


@pytest.mark.parametrize("folder", ["tests", "scripts"])
def test_nothing_imports_the_old_top_level_names(folder):
    files = [f for f in (REPO / folder).rglob("*.py") if "__pycache__" not in f.parts]
    assert files and _offenders(files, OLD_TOP_LEVEL) == {}


def test_only_tracking_imports_mlflow():
    users = [str(f.relative_to(SRC)) for f in _files("bigrasp") if any(_under(n, ("mlflow",)) for n in _imports(f))]
    assert users == ["tracking.py"]
