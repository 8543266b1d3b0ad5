"""The layout shows the architecture: who may import what, checked on the source."""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "usd_skin_transfer"

#: Folder (relative to the package) -> the package's own parts it may import.
#: ``""`` is the top level (errors, settings, cli), which sees everything.
MAY_IMPORT = {
    "core": {"errors", "settings", "lazy", "core"},
    "quality": {"errors", "settings", "core", "quality"},
    "usd": {"errors", "settings", "core", "quality", "usd", ""},
    "batch": {"errors", "settings", "core", "quality", "usd", "batch", ""},
}
#: Modules outside ``usd/`` that may import ``pxr`` (none: USD's diagnostics have their
#: home in ``usd.diagnostics``).
PXR_OUTSIDE_USD = set()


def _modules():
    return sorted(p for p in PACKAGE.rglob("*.py") if "__pycache__" not in p.parts)


def _imports(path):
    """Absolute dotted names of everything ``path`` imports (its own package's resolved)."""
    module = ".".join(("usd_skin_transfer",) + path.relative_to(PACKAGE).with_suffix("").parts)
    package = module if path.name == "__init__.py" else module.rsplit(".", 1)[0]
    names = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = package.rsplit(".", node.level - 1)[0] if node.level else ""
            target = ".".join(p for p in (base, node.module or "") if p)
            names += [target] if node.module else [f"{target}.{a.name}" for a in node.names]
    return names


def _part(name):
    """The package part a dotted name falls in: 'core', 'usd', 'errors', ... or None (foreign)."""
    parts = name.split(".")
    if parts[0] != "usd_skin_transfer":
        return None
    top = {p.stem for p in PACKAGE.iterdir() if p.suffix == ".py" or (p / "__init__.py").is_file()}
    return parts[1] if len(parts) > 1 and parts[1] in top - {"__init__"} else ""


@pytest.mark.parametrize("path", _modules(), ids=lambda p: str(p.relative_to(PACKAGE)))
def test_only_the_usd_side_imports_pxr(path):
    rel = path.relative_to(PACKAGE)
    if rel.parts[0] == "usd" or str(rel) in PXR_OUTSIDE_USD:
        return
    pxr = [n for n in _imports(path) if n.split(".")[0] == "pxr"]
    assert pxr == [], f"{rel} imports {pxr}"


@pytest.mark.parametrize("folder", sorted(MAY_IMPORT))
def test_each_folder_imports_only_what_it_may(folder):
    wrong = {}
    for path in (PACKAGE / folder).rglob("*.py"):
        parts = {_part(n) for n in _imports(path)} - {None}
        if parts - MAY_IMPORT[folder]:
            wrong[str(path.relative_to(PACKAGE))] = sorted(parts - MAY_IMPORT[folder])
    assert wrong == {}


def test_the_numeric_core_runs_without_usd():
    code = ("import sys; sys.modules['pxr'] = None\n"
            "import numpy as np\n"
            "from usd_skin_transfer.core import transfer_weights\n"
            "V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0.]])\n"
            "F = np.array([[0, 1, 2], [1, 3, 2]])\n"
            "r = transfer_weights(V, F, np.eye(4)[:, :2] + 0.5, V, F)\n"
            "assert np.allclose(r.weights.sum(axis=1), 1)\n"
            "assert sys.modules['pxr'] is None\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr


def test_dask_loads_only_when_a_batch_runs():
    code = ("import sys, usd_skin_transfer.cli, usd_skin_transfer.batch.runner, "
            "usd_skin_transfer.batch.command; print('distributed' in sys.modules)")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.stdout.split() == ["False"], proc.stderr


def test_importing_the_package_does_not_start_usd():
    code = "import sys, usd_skin_transfer; print('pxr' in sys.modules)"
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.stdout.split() == ["False"], proc.stderr


def test_public_front_doors():
    import usd_skin_transfer
    from usd_skin_transfer import TransferSettings, transfer_stage, transfer_weights
    from usd_skin_transfer.core import results, transfer
    from usd_skin_transfer.usd import pipeline

    assert transfer_weights is transfer.transfer_weights
    assert transfer_stage is pipeline.transfer_stage
    assert usd_skin_transfer.TransferResult is results.TransferResult
    assert TransferSettings().max_angle > 0
    assert set(usd_skin_transfer.__all__) <= set(dir(usd_skin_transfer))


def test_the_code_follows_the_projects_lint_rules():
    # pyproject.toml's [tool.ruff]: pyflakes and pycodestyle, imports in sections, 120 columns.
    pytest.importorskip("ruff")
    root = PACKAGE.parent
    done = subprocess.run([sys.executable, "-m", "ruff", "check", "--no-cache", "usd_skin_transfer", "benchmarks",
                           "tests", "schemas"], cwd=root, capture_output=True, text=True)
    assert done.returncode == 0, done.stdout + done.stderr
