"""The built wheel ships the schema files and registers SkinTransferAPI from them."""

import importlib.util
import json
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SCHEMA_FILES = ("plugInfo.json", "generatedSchema.usda", "schema.usda")
# What the build needs; copied so building never writes build/ or *.egg-info into the checkout.
SOURCES = ("pyproject.toml", "README.md", "LICENSE", "usd_skin_transfer", "schemas")

_PROBE = """
import json
from usd_skin_transfer.usd import schema_definition
print(json.dumps({"registered": schema_definition.SCHEMA_REGISTERED,
                  "plugin_dir": str(schema_definition.PLUGIN_DIR), "module": schema_definition.__file__}))
"""


def _copy_sources(dest):
    """Copy the files a wheel build needs from the checkout into ``dest``."""
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", "*.egg-info", "build")
    dest.mkdir()
    for name in SOURCES:
        src = REPO / name
        if src.is_dir():
            shutil.copytree(src, dest / name, ignore=ignore)
        elif src.is_file():
            shutil.copy2(src, dest / name)
    return dest


def _pip(*args, cwd):
    """Run pip of the current interpreter; fail the test with its output on error."""
    proc = subprocess.run([sys.executable, "-m", "pip", *args], cwd=cwd, capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr


@pytest.mark.slow
@pytest.mark.skipif(importlib.util.find_spec("pip") is None, reason="pip is not installed")
def test_installed_wheel_registers_schema_from_package_data(tmp_path):
    src = _copy_sources(tmp_path / "src")
    _pip("wheel", "--no-deps", "-q", "-w", str(tmp_path / "dist"), str(src), cwd=tmp_path)
    wheel, = (tmp_path / "dist").glob("usd_skin_transfer-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    for name in SCHEMA_FILES:
        assert f"usd_skin_transfer/schemas/{name}" in names
    for init in (REPO / "usd_skin_transfer").rglob("__init__.py"):   # every subpackage ships
        assert init.relative_to(REPO).as_posix() in names

    site = tmp_path / "site"
    _pip("install", "--no-deps", "-q", "--target", str(site), str(wheel), cwd=tmp_path)
    env = {k: v for k, v in os.environ.items() if k != "PXR_PLUGINPATH_NAME"}
    env["PYTHONPATH"] = str(site)  # the checkout must not be importable
    proc = subprocess.run([sys.executable, "-c", _PROBE], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout.strip().splitlines()[-1])

    plugin_dir = Path(out["plugin_dir"]).resolve()
    assert out["registered"] is True, proc.stderr
    assert Path(out["module"]).resolve().is_relative_to(site.resolve())
    assert plugin_dir == (site / "usd_skin_transfer" / "schemas").resolve()
    assert not plugin_dir.is_relative_to(REPO)
    for name in SCHEMA_FILES:
        assert (plugin_dir / name).is_file()
