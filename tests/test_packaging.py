"""A normal (non-editable) wheel holds every subpackage and the Zoo files."""

import subprocess
import sys
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _packages_in(root: Path, top: str) -> set[str]:
    return {str(p.parent.relative_to(root)).replace("/", ".") for p in (root / top).rglob("__init__.py")}


def test_wheel_contains_every_subpackage(tmp_path):
    result = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", str(ROOT), "--no-deps", "--no-build-isolation", "-w", str(tmp_path), "-q"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode == 0, result.stderr[-2000:]
    (wheel,) = tmp_path.glob("sb3_gaxnet-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    expected = {f"{package.replace('.', '/')}/__init__.py" for package in _packages_in(ROOT, "sb3_gaxnet")}
    expected |= {f"uav_urllc/{p.name}" for p in (ROOT / "envs" / "uav_urllc").glob("*.py")}
    expected |= {f"sb3_gaxnet/zoo_configs/{p.name}" for p in (ROOT / "zoo_configs").glob("*.yml")}
    assert expected <= names, sorted(expected - names)
    assert not any(name.startswith(("tests/", "envs/")) for name in names)
