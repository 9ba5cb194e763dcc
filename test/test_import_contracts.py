"""The import contracts of .importlinter hold: cli/ is the top layer, data/ does not use the simulation
wing, and no import cycles between siblings.

`lint-imports` (import-linter, requirements-dev.txt) checks them; a copy of the package with a
violation of each shows that the check would catch one.
"""

from __future__ import annotations

import configparser
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "radar_diffusion_ros"
CONFIG = ROOT / ".importlinter"


def lint_imports(package_parent: Path) -> subprocess.CompletedProcess:
    """lint-imports with this repository's contracts on the package found in ``package_parent``."""
    command = shutil.which("lint-imports", path=str(Path(sys.executable).parent))
    if command is None:
        pytest.fail(
            "lint-imports is not installed (import-linter is in requirements-dev.txt; run scripts/setup_venv.sh)"
        )
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(package_parent), os.environ.get("PYTHONPATH", "")]))
    return subprocess.run(
        [command, str(CONFIG), "--no-cache"],
        cwd=package_parent,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )


def contract(name: str) -> configparser.SectionProxy:
    parser = configparser.ConfigParser()
    parser.read(CONFIG)
    return parser[f"importlinter:contract:{name}"]


def listed(section: configparser.SectionProxy, key: str) -> set[str]:
    return {line.strip() for line in section[key].splitlines() if line.strip()}


def test_the_import_contracts_hold():
    result = lint_imports(ROOT)
    assert result.returncode == 0, result.stdout[-4000:] + result.stderr[-2000:]
    assert "Contracts: 3 kept, 0 broken." in result.stdout


def test_every_module_but_cli_is_below_cli():
    top_level = {
        f"radar_diffusion_ros.{path.stem if path.is_file() else path.name}"
        for path in PACKAGE.iterdir()
        if (path.suffix == ".py" and path.stem != "__init__") or (path / "__init__.py").is_file()
    }
    section = contract("cli-on-top")
    assert listed(section, "forbidden_modules") == {"radar_diffusion_ros.cli"}
    assert listed(section, "source_modules") == top_level - {"radar_diffusion_ros.cli"}


def test_an_upward_import_a_simulator_import_and_a_cycle_break_the_contracts(tmp_path):
    copy = tmp_path / "radar_diffusion_ros"
    shutil.copytree(PACKAGE, copy, ignore=shutil.ignore_patterns("models", "calib", "__pycache__", "*.onnx"))
    (copy / "radar" / "upward.py").write_text("from ..cli import main  # noqa: F401\n")
    (copy / "grid.py").write_text((copy / "grid.py").read_text() + "\nfrom . import pipeline  # noqa: E402,F401\n")
    (copy / "data" / "simulated.py").write_text("from ..sim import sources  # noqa: F401\n")
    result = lint_imports(tmp_path)
    assert result.returncode != 0
    assert "radar_diffusion_ros.radar.upward -> radar_diffusion_ros.cli" in result.stdout
    assert "No cycles are allowed in radar_diffusion_ros." in result.stdout
    assert "radar_diffusion_ros.data.simulated -> radar_diffusion_ros.sim.sources" in result.stdout
    assert "Contracts: 0 kept, 3 broken." in result.stdout
