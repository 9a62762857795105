"""The MJCF facts cache: same answers as MuJoCo, corrupt entries rebuilt, concurrent
writers safe, and an unchanged robot linted and compiled without importing MuJoCo."""

from __future__ import annotations

import json
import multiprocessing as mp
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from openral_cfg import facts_cache
from openral_cfg.description import mjcf
from openral_cfg.lint import kinematics
from openral_cfg.lint.pipeline import lint_file

REPO = Path(__file__).resolve().parents[2]
ROBOTS = REPO / "robots"
CASES = REPO / "tests" / "cases" / "invalid"
# numpy too: a warm lint or JSON plan of a format-1 robot computes nothing numeric.
HEAVY = ("mujoco", "pyoctomap", "openral_cfg.runtime", "rosbags", "cyclonedds", "numpy")


@pytest.fixture
def cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """A fresh cache folder, and empty in-process caches (so the disk is what answers)."""
    root = tmp_path / "cache"
    monkeypatch.setenv(facts_cache.ENV_DIR, str(root))
    monkeypatch.setattr(mjcf, "_CACHE", {})
    monkeypatch.setattr(kinematics, "_RESULTS", {})
    return root


def entries(root: Path, kind: str) -> list[Path]:
    return sorted((root / f"v{facts_cache.FORMAT_VERSION}" / kind).glob("*.json"))


def test_cache_dir_follows_the_environment(monkeypatch: pytest.MonkeyPatch,
                                           tmp_path: Path) -> None:
    monkeypatch.delenv(facts_cache.ENV_DIR, raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert facts_cache.cache_dir() == tmp_path / "xdg" / "openral"
    monkeypatch.setenv("XDG_CACHE_HOME", "relative/ignored")  # XDG: relative is invalid
    assert facts_cache.cache_dir() == Path.home() / ".cache" / "openral"
    monkeypatch.setenv(facts_cache.ENV_DIR, str(tmp_path / "mine"))
    assert facts_cache.cache_dir() == tmp_path / "mine"
    monkeypatch.setenv(facts_cache.ENV_DIR, "off")
    assert facts_cache.cache_dir() is None
    facts_cache.put("mjcf", "k", {"a": 1})  # off: a no-op, never an error
    assert facts_cache.get("mjcf", "k") is None


def test_cached_facts_and_findings_equal_the_uncached_ones(cache: Path) -> None:
    fresh = lint_file(ROBOTS / "panda_mobile" / "robot.yaml", ROBOTS)
    assert len(entries(cache, "mjcf")) == 1 and len(entries(cache, "fk")) == 1
    mjcf._CACHE.clear()
    kinematics._RESULTS.clear()
    again = lint_file(ROBOTS / "panda_mobile" / "robot.yaml", ROBOTS)
    assert again.mjcf == fresh.mjcf and again.diagnostics == fresh.diagnostics
    assert fresh.mjcf is not None and len(fresh.mjcf.cameras) >= 2


@pytest.mark.parametrize("case", ["kinematics_axis_sign", "mjcf_does_not_compile"])
def test_a_finding_read_back_from_the_cache_is_the_same_finding(cache: Path, case: str) -> None:
    path = CASES / case / "robot.yaml"
    first = lint_file(path)
    assert any(d.is_error for d in first.diagnostics)
    mjcf._CACHE.clear()
    kinematics._RESULTS.clear()
    assert lint_file(path).diagnostics == first.diagnostics


@pytest.mark.parametrize("garbage", [b"", b"{not json", b"[]", b'{"kind": "mjcf"}',
                                     b'{"kind": "mjcf", "key": "other", "payload": {}}',
                                     b"\xff\xfe"])
def test_a_corrupt_entry_is_ignored_and_rebuilt(cache: Path, garbage: bytes) -> None:
    robot = ROBOTS / "franka_panda" / "robot.yaml"
    expected = lint_file(robot, ROBOTS)
    (entry,) = entries(cache, "mjcf")
    good = entry.read_bytes()
    entry.write_bytes(garbage)
    mjcf._CACHE.clear()
    kinematics._RESULTS.clear()
    assert lint_file(robot, ROBOTS) == expected
    assert entry.read_bytes() == good  # rebuilt in place


def test_a_well_formed_entry_of_the_wrong_shape_is_rebuilt(cache: Path) -> None:
    robot = ROBOTS / "franka_panda" / "robot.yaml"
    expected = lint_file(robot, ROBOTS)
    (entry,) = entries(cache, "mjcf")
    doc = json.loads(entry.read_text())
    doc["payload"]["cameras"] = [{"name": 3}]
    entry.write_text(json.dumps(doc))
    mjcf._CACHE.clear()
    assert lint_file(robot, ROBOTS).mjcf == expected.mjcf


def _writer(args: tuple[str, str, int]) -> bool:
    root, key, n = args
    os.environ[facts_cache.ENV_DIR] = root
    payload = {"cameras": [], "joints": [f"j{i}" for i in range(2000)], "bodies": []}
    for _ in range(n):
        facts_cache.put("mjcf", key, payload)
        got = facts_cache.get("mjcf", key)
        if got is not None and got != payload:  # a half-written file would show here
            return False
    return True


def test_concurrent_writers_leave_one_whole_entry(tmp_path: Path) -> None:
    root = str(tmp_path / "cache")
    with mp.get_context("fork").Pool(4) as pool:
        assert all(pool.map(_writer, [(root, "samekey", 50)] * 4))
    files = list((tmp_path / "cache").rglob("*"))
    assert [f.name for f in files if f.is_file()] == ["samekey.json"]  # no temp files left


def _modules_after(args: list[str], cwd: Path, env: dict[str, str]) -> set[str]:
    """Run the real CLI in a fresh interpreter; the heavy modules it imported."""
    code = (
        "import sys\n"
        "from openral_cfg.cli import app\n"
        "try:\n"
        f"    app({args!r}, standalone_mode=False)\n"
        "except SystemExit:\n"
        "    pass\n"
        f"print('HEAVY=' + ','.join(m for m in {HEAVY!r} if m in sys.modules), "
        "file=sys.stderr)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], cwd=cwd, env=env, check=True,
                         capture_output=True, text=True, timeout=120)
    (line,) = [ln for ln in out.stderr.splitlines() if ln.startswith("HEAVY=")]
    return set(filter(None, line.removeprefix("HEAVY=").split(",")))


def test_help_lint_and_warm_plan_import_no_heavy_module(tmp_path: Path) -> None:
    env = {**os.environ, facts_cache.ENV_DIR: str(tmp_path / "cache")}
    shutil.copytree(ROBOTS, tmp_path / "robots")
    assert _modules_after(["--help"], tmp_path, env) == set()
    assert _modules_after(["lint", "--help"], tmp_path, env) == set()
    # Cold: MuJoCo compiles the MJCF (so the check below can tell the difference).
    assert "mujoco" in _modules_after(["lint", "robots"], tmp_path, env)
    assert _modules_after(["lint", "robots"], tmp_path, env) == set()
    plan = ["plan", "--robot", "panda_mobile", "--enable-octomap", "--format", "json"]
    # With the voxel check on, the plan measures the start pose's clearances (OR455)
    # against the scene, which lint never reads: the first such plan compiles the scene.
    assert "mujoco" in _modules_after(plan, tmp_path, env)
    assert _modules_after(plan, tmp_path, env) == set()
    # The launch file embeds the generated URDF (capsule end points: numpy), nothing more.
    assert _modules_after([*plan[:-1], "launch"], tmp_path, env) == {"numpy"}
    # An edited MJCF is a new hash: MuJoCo runs again.
    xml = tmp_path / "robots" / "panda_mobile" / "panda_mobile.xml"
    xml.write_text(xml.read_text() + "\n<!-- edited -->\n")
    assert "mujoco" in _modules_after(plan, tmp_path, env)
