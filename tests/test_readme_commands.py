"""The README's commands work verbatim after the quick start (issue 10, acceptance 5).

The commands are read from README.md when the tests are collected, never copied here, so an edited
README is what is tested:

* every line of a ``bash`` code block, split at ``&&`` / ``;`` (the comment after ``#`` is the line's
  note: its stated run time, and "not certified" / "fails" where the README says the command fails);
* every inline code span of the prose that starts with ``hai-analysis`` or ``python examples/``.

Each command is first parsed by the CLI itself (click, in this process: the subcommand exists, every
option and choice is known, arguments have the right types and count), so a renamed option or
subcommand fails here even for a command that is too slow to run.  Then it is run, with the installed
``hai-analysis`` of this interpreter's environment (``sys.executable``'s bin folder; ``python`` is
``sys.executable``), in a temporary copy of the repository, so that relative paths such as
``examples/...`` and ``certificates/...`` resolve and ``out/...`` starts empty as in a fresh clone.
It must exit 0, or 1 where its README note says it is "not certified" or "fails"; a ``--json``
command must print exactly one JSON document; the ``--out`` it writes (given, or the command's own
default) must exist afterwards.

Commands that read or write the same files (``certify ... --out cert.json`` then ``verify cert.json``,
or several commands writing ``out/paper``) form a *chain*: they run in README order in one folder.
Independent chains are separate tests (so that pytest-xdist can spread them).  A command whose parsed
arguments equal those of an earlier one (``hai-analysis paper`` and ``hai-analysis paper --out
out/paper``, the quick start's ``paper`` and the command-line section's) is run once.

Small sizes: the README's full-size runs take minutes (numbers in :data:`REDUCED`); those commands are
run with the size options of :data:`REDUCED` replaced or added, each reason stated there.  Every
command with a size is run (:data:`PARSE_ONLY`, commands parsed but not run, is empty).  Commands with a placeholder (``CERT``, ``NAME``, ``FILE``) are
prose templates, not commands: they are skipped (parsed where the placeholder is not a file).
The quick start's own setup steps (``python3 -m venv``, ``pip install``) are what produced the
environment under test, and ``python -m pytest`` is the suite this file belongs to: not run again.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import shlex
import shutil
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

import click
import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
BIN = Path(sys.executable).parent
HAI = BIN / "hai-analysis"

#: Longest a single (reduced) command may take [s] before the test fails.
TIMEOUT = 600

#: ``{subcommand: ((option, value, reason), ...)}``: size options set (replaced, or added) before running.
#: ``value`` is a string, :data:`FLAG` (a flag added), or a function of the command's arguments that
#: returns either or None (left as the README has it).  Times: wall-clock on this 2-core machine, measured.
FLAG = object()
REDUCED: dict[str, tuple[tuple[str, object, str], ...]] = {
    "certify": (
        ("--tau", lambda a: None if {"--tau", "--tau-p", "--tau-c"} & set(a) else "0.1",
         "the search for tau* (a bisection of LMI solves) becomes one requested tau, as in the README's own "
         "`certify linear_hai --tau-p 0.2 --tau-c 0.5` (with other jobs running: `certify search_and_rescue` "
         "48 s -> 19 s, `--set controller=feedforward` 220 s -> 17 s, `--method lifted` 34 s -> 11 s); 0.1 s "
         "is the paper's smallest tau, below every tau* the README reports (closed form 0.162 s the smallest)"),
        ("--no-front", FLAG, "the (tau_p, tau_c) front is 7 more solves of two-sampler models; one-sampler "
                             "loops have none"),
        ("--set", lambda a: "n_agents=3" if "--no-hooks" in a else None,
         "`--no-hooks` on the example: 35 min (README table) for the 21-state dense plant block of 10 agents; "
         "3 agents give a 7-state block through the same general pipeline (15 s measured); the 10-agent "
         "certificate is stored and re-verified by tests/test_certify_pipeline.py"),
    ),
    "tau-bounds": (
        ("--tau-hi", "0.1", "273 s measured for the example: the common-tau bisection up to 8 s and the 7-point "
                            "front; a bracket up to 0.1 s and a one-point front take the same path"),
        ("--front-grid", "0.1", "one front point instead of seven"),
    ),
    "validate": (
        ("--runs", "2", "README: 1000 arcs, about 4.5 min for the example; 2 arcs take every check and the report"),
        ("--falsify", "2", "40 falsification simulations by default; 2 take the search and its report"),
    ),
    "boundary": (
        ("--mission", lambda a: _first_mission(a), "every mission under both jump orders on a 9-point grid, then "
                                                   "bisection; one mission takes the same path"),
        ("--tol", lambda a: repr(_opt(a, "--tau-hi", 20.0) - _opt(a, "--tau-lo", 0.1)),
         "no bisection after the grid (the largest --tol the CLI accepts, tau_hi - tau_lo)"),
        ("--horizon", lambda a: repr(_opt(a, "--tau-hi", 20.0)),
         "40 s per run by default; the shortest horizon the CLI accepts is --tau-hi"),
    ),
}


def _opt(args: list[str], name: str, default: float) -> float:
    return float(args[args.index(name) + 1]) if name in args else default


def _first_mission(args: list[str]) -> str:
    from hai_analysis.library import MODELS

    name = args[args.index("--model") + 1] if "--model" in args else next(iter(MODELS))
    return MODELS[name].missions[0]


#: The sweep spec's size keys replaced in the copy of the spec file (``sweep`` commands):
#: the full example is 3 missions x 20 tau x 50 commanders = 3000 runs over 40 s (13 min 15 s,
#: README); the reduced one is 1 mission x 2 tau x 2 commanders over 2 s, through the same Dask path.
SWEEP_SPEC_SIZES = {
    "missions": '["A"]',
    "tau": '{ start = 0.5, stop = 1.0, num = 2, spacing = "log" }',
    "horizon": "2.0",
    "n": "2",
    "chunk_size": "2",
}

#: ``(subcommand, argument or option that identifies the command, reason)``: parsed by the CLI, not run.
#: These have no size option; each is measured on this 2-core machine with other jobs running.
#: ``(subcommand, marker, reason)`` of commands parsed by the CLI but not run: none today.
PARSE_ONLY: tuple = ()

#: First words of the setup steps of the quick start, and why they are not run here.
SETUP_STEPS = {
    ("python3", "-m", "venv"): "the quick start's own setup: the environment under test is its result",
    ("pip", "install"): "the quick start's own setup: the environment under test is its result",
    ("python", "-m", "pytest"): "the test suite that this test is part of",
    ("python", "benchmarks/run_all.py"): "the benchmarks: tests/test_benchmarks_quick.py runs `run_all.py --quick`; "
                                         "the full mode measures (17 min) and tests nothing more",
}

PLACEHOLDER = re.compile(r"\b[A-Z][A-Z_]{2,}\b")
#: A stated run time closes the comment: "# 2 s", "# ... (1 s)", "# ... (about 4 min with ...)".
TIME_NOTE = re.compile(r"(?:^|\()(?:about |~)?\d+(?:\.\d+)?\s*(?:ms|s|min|h)\b[^()]*\)?$")
NEGATIVE_NOTE = re.compile(r"\bnot certified\b|\bfails\b")


@dataclass
class Command:
    """One README command: its words after the program, where it stands, its note."""

    program: str                 # "hai-analysis" or "python"
    args: list[str]
    line: int
    text: str
    note: str = ""               # the comment after '#' on its line ('' for inline spans)
    inline: bool = False
    skip: str = ""               # reason it is not run ('' : run)
    expected: int = 0
    params: dict = field(default_factory=dict)

    @property
    def sub(self) -> str:
        return self.args[0] if self.program == "hai-analysis" and self.args else ""

    def label(self) -> str:
        return f"L{self.line}:{' '.join([self.program, *self.args])[:70]}"


# --- reading the README ----------------------------------------------------------------------------------------

def _split_words(line: str) -> tuple[list[list[str]], str]:
    """Shell words of ``line`` split at && ; || | into segments, and the comment."""
    lex = shlex.shlex(line, posix=True, punctuation_chars=";&|")
    lex.whitespace_split = True
    lex.commenters = ""
    words, note = [], ""
    while True:
        tok = lex.get_token()
        if tok is None or tok == lex.eof:
            break
        if tok.startswith("#"):
            note = (tok + lex.instream.read()).lstrip("#").strip()
            break
        words.append(tok)
    segments, cur = [], []
    for w in words:
        if w in ("&&", ";", "||", "|"):
            segments.append(cur)
            cur = []
        else:
            cur.append(w)
    segments.append(cur)
    return [s for s in segments if s], note


def _program(words: list[str]) -> tuple[str, list[str]] | None:
    """``("hai-analysis", args)`` or ``("python", args)`` for a README command, else None."""
    if not words:
        return None
    head = words[0]
    if head in ("hai-analysis", ".venv/bin/hai-analysis"):
        return "hai-analysis", words[1:]
    if head in ("python", "python3", ".venv/bin/python") and len(words) > 1 and words[1].startswith("examples/"):
        return "python", words[1:]
    return None


def _setup_reason(words: list[str]) -> str:
    norm = [Path(words[0]).name, *words[1:]]
    for key, why in SETUP_STEPS.items():
        if tuple(norm[:len(key)]) == key:
            return why
    return ""


def readme_commands(text: str) -> tuple[list[Command], list[tuple[int, str, str]]]:
    """The README's commands, and its other shell lines ``(line, text, reason not run)``."""
    commands, others = [], []
    fence, lang = False, ""
    prose: list[tuple[int, str]] = []
    for no, raw in enumerate(text.splitlines(), 1):
        stripped = raw.strip()
        if stripped.startswith("```"):
            fence, lang = (not fence), stripped[3:].strip().lower()
            continue
        if not fence:
            prose.append((no, raw))
            continue
        if lang not in ("bash", "sh", "shell", "console") or not stripped or stripped.startswith("#"):
            continue
        segments, note = _split_words(stripped)
        for words in segments:
            found = _program(words)
            if found is None:
                others.append((no, " ".join(words), _setup_reason(words) or "not a hai-analysis command"))
                continue
            commands.append(Command(found[0], found[1], no, " ".join(words), note=note))
    # inline code spans of the prose (a span may run over a line break)
    joined = "\n".join(line for _no, line in prose)
    starts = [0]
    for _no, line in prose:
        starts.append(starts[-1] + len(line) + 1)
    for m in re.finditer(r"`([^`]+)`", joined):
        span = " ".join(m.group(1).split())
        if not (span.startswith("hai-analysis ") or span.startswith("python examples/")) or "\\|" in span:
            continue
        idx = next(i for i in range(len(prose)) if starts[i + 1] > m.start())
        found = _program(shlex.split(span))
        if found is not None:
            commands.append(Command(found[0], found[1], prose[idx][0], span, inline=True))
    commands.sort(key=lambda c: c.line)
    return commands, others


# --- the CLI's own parser ----------------------------------------------------------------------------------------

def cli_parse(args: list[str]) -> tuple[click.Command, dict]:
    """Parse ``hai-analysis ARGS`` with the CLI's click groups, without running it.

    Returns the leaf command and its parsed parameters; raises :class:`click.ClickException` on a
    usage error (unknown subcommand or option, bad choice or type, missing or extra argument)."""
    from hai_analysis.cli import main

    cmd, name, parent, rest = main, "hai-analysis", None, list(args)
    while True:
        ctx = cmd.make_context(name, rest, parent=parent)
        if not isinstance(cmd, click.Group):
            return cmd, dict(ctx.params)
        pending = [*getattr(ctx, "_protected_args", []), *ctx.args]
        if not pending:
            return cmd, dict(ctx.params)
        name, cmd, rest = cmd.resolve_command(ctx, pending)
        parent = ctx


@contextlib.contextmanager
def _working_folder(folder: Path):
    """``click.Path(exists=True)`` resolves relative paths against the working folder."""
    here = os.getcwd()
    os.chdir(folder)
    try:
        yield
    finally:
        os.chdir(here)


def _out_param(params: dict) -> str | None:
    for key in ("out", "out_dir"):
        if params.get(key) is not None:
            return os.path.normpath(str(params[key]))
    return None


# --- the plan: which commands run, reduced how, in which chains -----------------------------------------------------

def _classify(commands: list[Command]) -> None:
    for c in commands:
        if NEGATIVE_NOTE.search(c.note):
            c.expected = 1
        if c.program == "hai-analysis" and any(PLACEHOLDER.search(a) for a in c.args if not a.startswith("-")):
            c.skip = (f"a prose template with a placeholder ({', '.join(PLACEHOLDER.findall(c.text))}), "
                      "not a command; the same command with real arguments is in the README's code blocks")
            continue
        for sub, marker, why in PARSE_ONLY:
            if c.sub == sub and marker in c.args:
                c.skip = f"parsed only: {why}"


def _reduced_args(c: Command) -> list[str]:
    args = list(c.args)
    for opt, value, _why in REDUCED.get(c.sub, ()):
        value = value(c.args) if callable(value) else value
        if value is None or (value is FLAG and opt in args):
            continue
        if value is FLAG:
            args.append(opt)
        elif opt in args:
            args[args.index(opt) + 1] = value
        else:
            args += [opt, value]
    return args


def _touches(c: Command) -> set[str]:
    """Relative paths the command writes (its --out) or names that a fresh clone does not have."""
    paths = set()
    out = _out_param(c.params) if c.program == "hai-analysis" else None
    if c.program == "python" and "--out" in c.args:
        out = os.path.normpath(c.args[c.args.index("--out") + 1])
    if out:
        paths.add(out)
    for a in c.args:
        if not a.startswith("-") and ("/" in a or a.endswith((".json", ".toml"))) and not (ROOT / a).exists():
            paths.add(os.path.normpath(a))
    return paths


def plan(text: str) -> tuple[list[list[Command]], list[Command], list[Command]]:
    """``(chains, parse_only, duplicates)`` of the README's commands."""
    commands, _others = readme_commands(text)
    _classify(commands)
    for c in commands:
        if c.program == "hai-analysis" and not c.skip:
            try:
                with _working_folder(ROOT):
                    c.params = cli_parse(c.args)[1]
            except click.ClickException:
                c.params = {}            # reported by the chain's test, where its files exist
    runnable, duplicates, seen = [], [], {}
    for c in commands:
        if c.skip:
            continue
        key = (c.program, c.sub, tuple(sorted((k, repr(v)) for k, v in c.params.items()))) if c.params else \
              (c.program, tuple(c.args))
        if key in seen:
            c.skip = f"the same command (equal parsed arguments) as README line {seen[key].line}, run there"
            duplicates.append(c)
            continue
        seen[key] = c
        runnable.append(c)
    # union-find over shared paths: a chain runs in README order in one folder
    group = list(range(len(runnable)))

    def find(i):
        while group[i] != i:
            group[i] = group[group[i]]
            i = group[i]
        return i

    touched = [_touches(c) for c in runnable]
    for i in range(len(runnable)):
        for j in range(i):
            if any(a == b or a.startswith(b + os.sep) or b.startswith(a + os.sep)
                   for a in touched[i] for b in touched[j]):
                group[find(i)] = find(j)
    chains: dict[int, list[Command]] = {}
    for i, c in enumerate(runnable):
        chains.setdefault(find(i), []).append(c)
    parse_only = [c for c in commands if c.skip and c not in duplicates]
    return list(chains.values()), parse_only, duplicates


CHAINS, PARSE_ONLY_COMMANDS, DUPLICATES = plan(README.read_text(encoding="utf-8"))


# --- running ---------------------------------------------------------------------------------------------------

#: Top-level entries of the repository that a fresh clone does not have (outputs, environments, caches).
NOT_IN_A_CLONE = (".git", ".venv", "venv", "out", "build", "dist", ".pytest_cache", ".hypothesis", "*.egg-info")


def _copy_repository(dest: Path) -> Path:
    """A fresh-clone-like copy of the repository: no outputs, environments or caches."""
    top = shutil.ignore_patterns(*NOT_IN_A_CLONE)

    def ignore(folder, names):
        skipped = set(top(folder, names)) if Path(folder) == ROOT else set()
        return skipped | {n for n in names if n == "__pycache__"}

    shutil.copytree(ROOT, dest, ignore=ignore, symlinks=True)
    return dest


def _reduce_sweep_spec(path: Path) -> None:
    text = path.read_text(encoding="utf-8")
    for key, value in SWEEP_SPEC_SIZES.items():
        text, n = re.subn(rf"(?m)^(\s*{key}\s*=\s*)(\[[^\]]*\]|\{{[^}}]*\}}|[^#\n]*?)(\s*(#.*)?)$",
                          lambda m: m.group(1) + value + m.group(3), text, count=1)
        assert n == 1, f"{path}: no '{key} =' line to reduce (SWEEP_SPEC_SIZES is out of date with the spec)"
    path.write_text(text, encoding="utf-8")


def _env() -> dict:
    env = dict(os.environ)
    env["PATH"] = f"{BIN}{os.pathsep}{env.get('PATH', '')}"
    env["MPLBACKEND"] = "Agg"
    env["HAI_ANALYSIS_PROGRESS"] = "0"
    return env


def _check_parse(c: Command, cwd: Path) -> None:
    if c.program == "python":
        assert (cwd / c.args[0]).is_file(), f"README line {c.line}: {c.args[0]} does not exist"
        return
    try:
        with _working_folder(cwd):
            cli_parse(c.args)
    except click.ClickException as exc:
        pytest.fail(f"README line {c.line}: `{c.text}` is refused by the CLI's parser: {exc.format_message()}")


def _run(c: Command, cwd: Path) -> None:
    args = _reduced_args(c)
    if c.sub == "sweep":
        _reduce_sweep_spec(cwd / args[1])
    argv = [str(HAI), *args] if c.program == "hai-analysis" else [sys.executable, *args]
    res = subprocess.run(argv, cwd=cwd, env=_env(), capture_output=True, text=True, timeout=TIMEOUT,
                         stdin=subprocess.DEVNULL)
    shown = " ".join(shlex.quote(a) for a in [c.program, *args])
    assert res.returncode == c.expected, (
        f"README line {c.line}: `{shown}` exited {res.returncode}, expected {c.expected}\n"
        f"--- stdout\n{res.stdout[-3000:]}\n--- stderr\n{res.stderr[-3000:]}")
    if "--json" in args:
        json.loads(res.stdout)           # exactly one JSON document on standard output
    else:
        assert res.stdout.strip(), f"README line {c.line}: `{shown}` printed nothing"
    out = _out_param(c.params) if c.program == "hai-analysis" else (
        args[args.index("--out") + 1] if "--out" in args else None)
    if out is not None:
        p = cwd / out
        assert p.is_file() or (p.is_dir() and any(p.iterdir())), f"README line {c.line}: `{shown}` wrote no {out}"


@pytest.mark.slow
@pytest.mark.parametrize("chain", CHAINS, ids=[chain[0].label() for chain in CHAINS])
def test_readme_chain_runs(chain, tmp_path):
    """Each command of the chain, in README order in one copy of the repository: parsed, then run."""
    repo = _copy_repository(tmp_path / "repo")
    for c in chain:
        _check_parse(c, repo)
        _run(c, repo)


@pytest.mark.parametrize("command", PARSE_ONLY_COMMANDS, ids=[c.label() for c in PARSE_ONLY_COMMANDS])
def test_readme_command_not_run_is_still_parsed(command):
    """A command too slow to run, or a prose template, is parsed by the CLI (a template as far as
    its placeholders allow), then reported as skipped with the reason."""
    try:
        _check_parse(command, ROOT)
    except pytest.fail.Exception:
        if not PLACEHOLDER.search(command.text):
            raise
        # a placeholder that click resolves as a file (e.g. CERT) cannot be parsed further; an unknown
        # subcommand or option is still caught here:
        try:
            with _working_folder(ROOT):
                cli_parse(command.args)
        except click.BadParameter as exc:
            msg = exc.format_message()
            assert "exist" in msg and any(f"'{p}'" in msg for p in PLACEHOLDER.findall(command.text)), msg
    pytest.skip(command.skip)


def test_readme_commands_are_found():
    """The reader finds the README's commands (a broken reader must not make the tests above vacuous)."""
    text = README.read_text(encoding="utf-8")
    commands, others = readme_commands(text)
    in_blocks = [c for c in commands if not c.inline]
    n_lines = sum(1 for line in _block_lines(text) if "hai-analysis" in line or "examples/" in line)
    assert len(in_blocks) >= n_lines > 0
    assert {c.sub for c in commands} >= {"paper", "certify", "verify", "validate", "sweep", "boundary", "simulate",
                                         "models", "tau-bounds", "check-assumptions"}
    run = [c for chain in CHAINS for c in chain]
    assert len(run) + len(PARSE_ONLY_COMMANDS) + len(DUPLICATES) == len(commands)
    for _no, line, why in others:                 # every other shell line has a stated reason
        assert why != "not a hai-analysis command", f"README: unknown shell step {line!r}"


def _block_lines(text: str):
    fence, lang = False, ""
    for raw in text.splitlines():
        s = raw.strip()
        if s.startswith("```"):
            fence, lang = (not fence), s[3:].strip().lower()
        elif fence and lang in ("bash", "sh", "shell", "console") and s and not s.startswith("#"):
            yield s


def test_every_readme_command_line_states_its_run_time():
    """Each command line of the README's shell blocks carries its expected run time in its comment."""
    missing = [line for line in _block_lines(README.read_text(encoding="utf-8"))
               if not TIME_NOTE.search(_split_words(line)[1])]
    assert not missing, "README command lines without a run time in their comment:\n" + "\n".join(missing)
