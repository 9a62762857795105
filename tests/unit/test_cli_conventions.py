"""The CLI conventions people expect (issue 21): --version, shell completion, help that
reads at 80 columns, plural-correct counts, did-you-mean for robot/scene/start names,
no `:0:0` locations, and hints that add something. Exact strings and exit codes."""

from __future__ import annotations

import os
import subprocess
import sys
from importlib.metadata import version
from pathlib import Path

import pytest
from typer.testing import CliRunner

from openral_cfg.cli import app
from openral_cfg.commands.lint import summary
from openral_cfg.diagnostics import diag, format_text
from openral_cfg.wording import known_hint, plural

REPO = Path(__file__).resolve().parents[2]
runner = CliRunner()


def invoke(*args: str, **env: str) -> tuple[int, str, str]:
    result = runner.invoke(app, list(args), env=env or None)
    return result.exit_code, result.stdout, result.stderr


def cli(*args: str, cwd: Path, **env: str) -> subprocess.CompletedProcess[str]:
    """The installed entry point's code in a fresh interpreter (completion reads env)."""
    code = "from openral_cfg.cli import app; app(prog_name='openral')"
    return subprocess.run([sys.executable, "-c", code, *args], cwd=cwd,
                          env={**os.environ, **env}, capture_output=True, text=True,
                          timeout=120)


# --- --version ----------------------------------------------------------------------

def test_version_prints_the_distribution_version() -> None:
    code, out, err = invoke("--version")
    assert (code, out, err) == (0, f"openral-cfg {version('openral-cfg')}\n", "")
    assert version("openral-cfg") == "0.1.0"


def test_version_wins_over_a_command() -> None:  # eager: nothing else runs
    assert invoke("--version", "lint", "/nonexistent")[:2] == (0, "openral-cfg 0.1.0\n")


# --- shell completion -----------------------------------------------------------------

def test_show_completion_prints_a_bash_script() -> None:
    code, out, _ = invoke("--show-completion", "bash")
    assert code == 0
    assert "_OPENRAL_COMPLETE=complete_bash" in out
    assert "complete -o default -F _openral_completion openral" in out


def test_install_completion_writes_the_script_under_home(tmp_path: Path) -> None:
    proc = cli("--install-completion", "bash", cwd=tmp_path, HOME=str(tmp_path))
    assert proc.returncode == 0, proc.stderr
    script = tmp_path / ".bash_completions" / "openral.sh"
    assert "_OPENRAL_COMPLETE=complete_bash" in script.read_text()
    assert "source '" + str(script) + "'" in (tmp_path / ".bashrc").read_text()


def complete(words: str, cwd: Path) -> list[str]:
    """What bash completion offers for the last word of ``words``: the protocol the
    installed script speaks (environment in, one candidate a line out), in-process."""
    parts = words.split(" ")
    env = {"_OPENRAL_COMPLETE": "complete_bash", "COMP_WORDS": words,
           "COMP_CWORD": str(len(parts) - 1)}
    before = Path.cwd()
    os.chdir(cwd)
    try:
        result = runner.invoke(app, [], env=env, prog_name="openral")
    finally:
        os.chdir(before)
    assert result.exit_code == 0, result.output
    return result.stdout.split()


def test_completion_offers_commands_flags_robots_and_scenes(tmp_path: Path) -> None:
    assert complete("openral pl", tmp_path) == ["plan"]
    assert complete("openral plan --enable-o", tmp_path) == [
        "--enable-octomap", "--enable-octomap-kernel-check", "--enable-object-detector"]
    # No ./robots here: the bundled examples, as the command itself would use.
    assert complete("openral plan --robot ", tmp_path) == ["franka_panda", "panda_mobile"]
    assert complete("openral run --robot pa", tmp_path) == ["panda_mobile"]
    (tmp_path / "mine" / "robots" / "zeta").mkdir(parents=True)
    (tmp_path / "mine" / "robots" / "zeta" / "robot.yaml").write_text("")
    assert complete("openral plan --robots-dir mine/robots --robot ", tmp_path) == ["zeta"]
    assert complete("openral plan --scene k", tmp_path) == ["kitchen"]


# --- help at 80 columns ---------------------------------------------------------------

HELP_OF = [[], ["lint"], ["schema"], ["plan"], ["run"], ["node"], ["record"], ["examples"],
           ["examples", "copy"]]


@pytest.mark.parametrize("command", HELP_OF, ids=lambda c: " ".join(c) or "openral")
def test_help_fits_80_columns_without_type_noise(command: list[str]) -> None:
    code, out, _ = invoke(*command, "--help", COLUMNS="80")
    assert code == 0
    lines = out.splitlines()
    assert lines[0].startswith("Usage: openral")
    assert max(len(line) for line in lines) <= 80
    assert "<bool>" not in out and "…" not in out
    assert not [line for line in lines if line.rstrip().endswith("...") and "  " in line]
    assert invoke(*command, "-h", COLUMNS="80")[1] == out  # -h is --help


def test_the_octomap_flags_can_be_told_apart_at_80_columns() -> None:
    code, out, _ = invoke("plan", "--help", COLUMNS="80")
    assert code == 0
    lines = [line.strip() for line in out.splitlines()]
    assert "--enable-octomap / --no-enable-octomap" in lines
    assert "--enable-octomap-kernel-check / --no-enable-octomap-kernel-check" in lines
    assert "--enable-object-detector / --no-enable-object-detector" in lines
    assert "--robot NAME|PATH               robot NAME in --robots-dir, or a robot.yaml" in lines


def test_root_help_lists_every_command_whole() -> None:
    _, out, _ = invoke("--help", COLUMNS="80")
    assert "  plan      Compile a robot and flags into a safety-checked plan.\n" in out
    assert "  --version             print the version and exit\n" in out
    assert "  --install-completion  Install completion for the current shell.\n" in out


# --- plural-correct counts ------------------------------------------------------------

def test_plural() -> None:
    assert [plural(n, "error") for n in (0, 1, 2)] == ["0 errors", "1 error", "2 errors"]
    assert plural(1, "file") == "1 file" and plural(3, "index", "indices") == "3 indices"


def test_lint_summary_counts_in_words() -> None:
    err = diag("OR110", "x", path="a")
    warn = diag("OR337", "y", path="a")
    assert summary(1, [err]) == "openral lint: 1 file, 1 error, 0 warnings, 0 info"
    assert summary(2, [err, err, warn]) == "openral lint: 2 files, 2 errors, 1 warning, 0 info"


def test_lint_of_a_missing_path_says_1_error(tmp_path: Path) -> None:
    code, out, _ = invoke("lint", str(tmp_path / "nope"))
    assert code == 1
    assert out.splitlines() == [f"{tmp_path / 'nope'}: OR110 error: {tmp_path / 'nope'} does "
                                "not exist", "openral lint: 1 file, 1 error, 0 warnings, 0 info"]


def test_an_invalid_plan_file_counts_its_errors_in_words(tmp_path: Path) -> None:
    plan = tmp_path / "plan.json"
    plan.write_text("{}")
    code, _, err = invoke("run", str(plan))
    assert code == 1 and "OR503" in err
    assert "error(s)" not in err and "errors)" in err  # {} misses many fields


# --- no :0:0 ------------------------------------------------------------------------

def test_positions_of_zero_are_not_printed() -> None:
    assert format_text(diag("OR110", "m", path="p")) == "p: OR110 error: m"
    assert format_text(diag("OR110", "m", path="p", line=3)) == "p:3: OR110 error: m"
    assert format_text(diag("OR110", "m", path="p", line=3, col=4)) == "p:3:4: OR110 error: m"


def test_a_missing_plan_file_is_named_without_a_position(tmp_path: Path) -> None:
    code, _, err = invoke("run", str(tmp_path / "plan.json"))
    assert code == 1
    assert err.splitlines()[0] == f"{tmp_path / 'plan.json'}: OR503 error: no such plan file"
    assert ":0:0" not in err


# --- did-you-mean and hints -------------------------------------------------------------

def test_known_hint() -> None:
    assert known_hint("kichen", ["kitchen", "attic"], "scenes") == (
        "did you mean 'kitchen'? scenes: attic, kitchen")
    assert known_hint("zzz", ["kitchen"], "scenes") == "scenes: kitchen"
    assert known_hint("zzz", [], "start poses in kitchen") == "start poses in kitchen: none"


def test_a_misspelt_robot_gets_did_you_mean_and_the_flag_as_its_location(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(REPO)  # ./robots exists: it is used
    code, _, err = invoke("plan", "--robot", "panda_mobil")
    assert code == 1
    assert err.splitlines() == [
        "--robot: OR413 error: no robot.yaml for 'panda_mobil' in ./robots",
        "  hint: did you mean 'panda_mobile'? robots in ./robots: franka_panda, panda_mobile"]


def test_a_misspelt_scene_gets_did_you_mean(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(REPO)
    code, _, err = invoke("plan", "--robot", "panda_mobile", "--scene", "kichen")
    assert code == 1
    assert err.splitlines() == [
        "panda_mobile/robot.yaml: OR415 error: unknown scene 'kichen'",
        "  hint: did you mean 'kitchen'? scenes in scenes: kitchen"]


def test_a_misspelt_start_gets_did_you_mean(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(REPO)
    code, _, err = invoke("run", "--robot", "panda_mobile", "--start", "claer")
    assert code == 1
    assert err.splitlines() == [
        "panda_mobile/robot.yaml: OR452 error: scene kitchen has no start pose 'claer'",
        "  hint: did you mean 'clear'? start poses in kitchen: clear"]


def test_a_robots_dir_that_does_not_exist_is_named_not_hinted_at(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    code, _, err = invoke("plan", "--robot", "panda_mobile", "--robots-dir", "./robots")
    assert code == 1
    assert err.splitlines() == [
        "--robots-dir: OR413 error: robots does not exist",
        "  hint: `openral examples copy DIR` writes DIR/robots to start from; without "
        "--robots-dir, ./robots is used if it exists, else the bundled examples"]
    assert "pass --robots-dir DIR" not in err


def test_an_empty_robots_dir_says_so(tmp_path: Path) -> None:
    code, _, err = invoke("plan", "--robot", "a", "--robots-dir", str(tmp_path))
    assert code == 1
    assert err.splitlines() == [
        f"--robot: OR413 error: no robot.yaml for 'a' in {tmp_path}",
        f"  hint: {tmp_path} holds no robot folders (NAME/robot.yaml); `openral examples "
        "copy DIR` writes two to start from"]


def test_a_robot_path_that_does_not_exist_is_named(tmp_path: Path) -> None:
    code, _, err = invoke("plan", "--robot", str(tmp_path / "x" / "robot.yaml"))
    assert (code, err) == (1, f"--robot: OR413 error: no such file {tmp_path}/x/robot.yaml\n")
