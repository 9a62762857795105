"""`pip install .` leaves the checkout as it was: no build/ and no egg-info beside
setup.py (setuptools stages both in the source tree unless told otherwise). A real build
of a clean copy of the tracked files, like .ci/run's wheel check (which checks the same
after its own build); slow (~25 s: pip sets up an isolated build environment)."""

from __future__ import annotations

import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


@pytest.mark.slow
def test_building_a_wheel_leaves_no_build_folder_in_the_tree(tmp_path: Path) -> None:
    src = tmp_path / "src"
    tracked = subprocess.run(["git", "ls-files", "-z"], cwd=REPO, check=True,
                             capture_output=True).stdout.decode().split("\0")
    for name in filter(None, tracked):
        target = src / name
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_bytes((REPO / name).read_bytes())
    before = sorted(p.name for p in src.iterdir())
    subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "--wheel-dir",
                    str(tmp_path / "dist"), str(src)], check=True, timeout=600)
    assert sorted(p.name for p in src.iterdir()) == before  # no build/, no *.egg-info
    (wheel,) = (tmp_path / "dist").glob("openral_cfg-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    assert "openral_cfg/cli.py" in names
    assert "openral_cfg/bundled/schemas/robot.schema.json" in names
