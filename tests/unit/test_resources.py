"""Bundled files through the package, folder defaults, `openral examples copy`, the
robots dir's origin in the plan, and the shared launch flags."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
import typer
from typer.testing import CliRunner

from openral_cfg import resources
from openral_cfg.cli import app
from openral_cfg.commands.plan import PlanFormat
from openral_cfg.compiler.overrides import parse_scalar
from openral_cfg.description.loader import resolve_plain
from openral_cfg.render import FORMATS

REPO = Path(__file__).resolve().parents[2]
runner = CliRunner()


def invoke(*args: str) -> tuple[int, str, str]:
    result = runner.invoke(app, list(args))
    return result.exit_code, result.stdout, result.stderr


@pytest.mark.parametrize("kind", ["templates", "schemas", "robots", "scenes"])
def test_bundled_folders_hold_the_repository_files(kind: str) -> None:
    bundled = resources.bundled_dir(kind)  # type: ignore[arg-type]
    top = REPO / kind
    names = {p.relative_to(top) for p in top.rglob("*") if p.is_file()
             and "__pycache__" not in p.parts}
    assert names and names == {p.relative_to(bundled) for p in bundled.rglob("*")
                               if p.is_file() and "__pycache__" not in p.parts}


def test_examples_copy_writes_robots_and_scenes_and_never_overwrites(tmp_path: Path) -> None:
    code, out, _ = invoke("examples", "copy", str(tmp_path / "ex"))
    assert code == 0 and "wrote" in out
    assert sorted(p.name for p in (tmp_path / "ex").iterdir()) == ["robots", "scenes",
                                                                   "schemas"]
    copied = tmp_path / "ex" / "robots" / "panda_mobile" / "robot.yaml"
    assert copied.read_bytes() == (REPO / "robots" / "panda_mobile" / "robot.yaml").read_bytes()
    assert not list((tmp_path / "ex").rglob("__init__.py"))
    copied.write_text("edited")
    code, _, err = invoke("examples", "copy", str(tmp_path / "ex"))
    assert code == 1 and "already exists" in err
    assert copied.read_text() == "edited"
    assert not [p for p in (tmp_path / "ex").iterdir() if p.name.startswith(".")]


def test_examples_copy_into_a_file_is_a_usage_error(tmp_path: Path) -> None:
    (tmp_path / "f").write_text("")
    assert invoke("examples", "copy", str(tmp_path / "f"))[0] == 2


def plan_json(*extra: str) -> dict:
    code, out, err = invoke("plan", "--robot", "panda_mobile", "--format", "json", *extra)
    assert code == 0, err
    return json.loads(out)


def test_without_local_robots_the_bundled_examples_compile_and_the_plan_says_so(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    code, out, err = invoke("plan", "--robot", "panda_mobile", "--format", "json")
    assert code == 0 and "bundled example" in err
    plan = json.loads(out)
    assert plan["robot"]["robots_dir_origin"] == "bundled"
    assert plan["robot"]["description_path"] == "panda_mobile/robot.yaml"
    assert str(tmp_path) not in out and str(resources.bundled_dir("robots")) not in out
    code, out, _ = invoke("plan", "--robot", "panda_mobile", "--format", "launch")
    assert code == 0 and "LaunchDescription" in out


def test_local_robots_win_over_the_bundled_ones(tmp_path: Path,
                                               monkeypatch: pytest.MonkeyPatch) -> None:
    resources.copy_examples(tmp_path)
    monkeypatch.chdir(tmp_path)
    assert plan_json()["robot"]["robots_dir_origin"] == "working_dir"
    assert plan_json("--robots-dir", "robots")["robot"]["robots_dir_origin"] == "given"
    shutil.rmtree(tmp_path / "robots" / "franka_panda")
    code, _, err = invoke("plan", "--robot", "franka_panda")
    assert code == 1 and "OR413" in err  # ./robots exists: no silent fallback per robot


def test_plan_takes_scenes_dir(tmp_path: Path) -> None:
    (tmp_path / "scenes").mkdir()
    args = ("plan", "--robot", "panda_mobile", "--robots-dir", str(REPO / "robots"))
    code, _, err = invoke(*args, "--scenes-dir", str(tmp_path / "scenes"))
    assert code == 1 and "OR415" in err and "unknown scene 'kitchen'" in err
    assert invoke(*args, "--scenes-dir", str(REPO / "scenes"))[0] == 0


SHARED = ("--enable-octomap", "--enable-octomap-kernel-check", "--enable-object-detector",
          "--set", "--scene", "--robots-dir", "--scenes-dir")


def options_of(command: str) -> dict[str, tuple[str | None, object]]:
    """flag -> (help, default) of one command, as the real CLI declares it."""
    group = typer.main.get_group(app)
    params = group.get_command(None, command).params  # type: ignore[arg-type, union-attr]
    return {o: (p.help, p.default) for p in params for o in p.opts}  # type: ignore[attr-defined]


def test_plan_and_run_declare_the_launch_flags_identically() -> None:
    plan, run = options_of("plan"), options_of("run")
    for flag in SHARED:
        assert flag in plan and plan[flag] == run[flag], flag


def test_plan_formats_are_the_renderers() -> None:
    assert {f.value for f in PlanFormat} == set(FORMATS)


@pytest.mark.parametrize("text", ["0x10", "0o17", "12", "-3", "1.5", "1e3", ".5", "true",
                                  "False", "null", "~", "on", "yes", "name", "0x", "1_000"])
def test_set_reads_a_scalar_as_robot_yaml_does(text: str) -> None:
    assert parse_scalar(text) == resolve_plain(text)
    assert type(parse_scalar(text)) is type(resolve_plain(text))


def test_set_hex_is_sixteen_and_non_finite_stays_text() -> None:
    assert parse_scalar("0x10") == 16
    assert parse_scalar(".inf") == ".inf" and parse_scalar(".nan") == ".nan"
    assert parse_scalar("[1, 2]") == [1, 2]


def test_scenes_default_beside_the_robots_then_cwd_then_bundled(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    robots = tmp_path / "elsewhere" / "robots"
    robots.mkdir(parents=True)
    assert resources.scenes_dir(None, robots) == resources.bundled_dir("scenes")
    (tmp_path / "scenes").mkdir()
    assert resources.scenes_dir(None, robots) == Path("scenes")
    (tmp_path / "elsewhere" / "scenes").mkdir()
    assert resources.scenes_dir(None, robots) == tmp_path / "elsewhere" / "scenes"
    assert resources.scenes_dir(tmp_path / "x", robots) == tmp_path / "x"


def test_launch_flags_name_the_flag_of_a_bad_value() -> None:
    from openral_cfg.commands.flags import LaunchFlags

    with pytest.raises(typer.BadParameter) as bad:
        LaunchFlags.of(scene="not a name").options()
    assert bad.value.param_hint == "--scene"
    with pytest.raises(typer.BadParameter) as bad:
        LaunchFlags.of(sets=["nodot=1"]).options()
    assert bad.value.param_hint == "--set"
    with pytest.raises(typer.BadParameter) as bad:  # a field a command adds (extra=forbid)
        LaunchFlags.of().options(no_such_option=True)
    assert bad.value.param_hint == "--no-such-option"
    options = LaunchFlags.of(enable_octomap=True, enable_octomap_kernel_check=False).options()
    assert options.enable_octomap and not options.enable_octomap_kernel_check
    assert options.octomap_kernel_check_explicit and options.scene == resources.DEFAULT_SCENE
