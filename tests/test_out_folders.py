"""An --out folder that holds another command's outputs is refused before work unless --force (issue 10)."""

from __future__ import annotations

from pathlib import Path

import pytest
from click.testing import CliRunner

from hai_analysis._atomic import RUN_OUTPUTS
from hai_analysis.cli import main

ROOT = Path(__file__).resolve().parents[1]
TT_CERT = ROOT / "certificates" / "search_and_rescue" / "two_timer.json"
SIM = ["simulate", "--mission", "A", "--tau", "1", "--horizon", "2", "--no-figures"]
#: Each command with arguments that make it cheap; all are refused before work in these tests.
COMMANDS = {
    "simulate": SIM,
    "paper": ["paper"],
    "validate": ["validate", str(TT_CERT), "--runs", "1", "--falsify", "0", "--quiet"],
    "sweep": ["sweep", str(ROOT / "examples" / "sweep_example.toml"), "--quiet"],
    "boundary": ["boundary", "--quiet"],
}


def _snapshot(folder: Path) -> dict:
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in folder.rglob("*") if p.is_file()}


def _folder_of(command: str, tmp_path: Path) -> Path:
    out = tmp_path / f"out-of-{command}"
    out.mkdir()
    for name in RUN_OUTPUTS[command]:
        (out / name).write_bytes(b"outputs of an earlier " + command.encode())
    return out


@pytest.mark.parametrize("other", sorted(RUN_OUTPUTS))
@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_a_folder_of_another_run_is_refused_and_left_unchanged(command, other, tmp_path):
    if command == other:
        pytest.skip("the same command replaces its own outputs")
    out = _folder_of(other, tmp_path)
    before = _snapshot(out)
    res = CliRunner().invoke(main, [*COMMANDS[command], "--out", str(out)])
    assert res.exit_code == 2, res.output
    assert "holds the outputs of another run" in res.output and "--force" in res.output
    assert RUN_OUTPUTS[other][0] in res.output
    assert _snapshot(out) == before


def test_force_writes_beside_the_other_run_and_the_same_command_replaces_its_own(tmp_path):
    out = _folder_of("validate", tmp_path)
    res = CliRunner().invoke(main, [*SIM, "--out", str(out), "--force"])
    assert res.exit_code == 0, res.output
    assert (out / "arc.npz").exists() and (out / "validation.json").read_bytes().startswith(b"outputs of")
    again = CliRunner().invoke(main, [*SIM, "--out", str(out), "--force"])
    assert again.exit_code == 0, again.output
    own = tmp_path / "own"
    first = CliRunner().invoke(main, [*SIM, "--out", str(own)])
    second = CliRunner().invoke(main, [*SIM, "--out", str(own)])
    assert first.exit_code == 0 and second.exit_code == 0, second.output


def test_files_no_command_writes_do_not_count(tmp_path):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("my notes")
    res = CliRunner().invoke(main, [*SIM, "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert (out / "notes.txt").read_text() == "my notes" and (out / "summary.json").exists()
