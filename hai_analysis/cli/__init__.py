"""Command line: ``hai-analysis simulate | check-assumptions | paper | models``.

Models are named data: a built-in model name plus ``--set NAME=VALUE``
overrides; the CLI never imports or evaluates code a user names.  Every
command takes ``--json`` for a machine-readable summary on standard
output.  Exit codes: 0 success, 1 a run that ended early (see its
termination cause), 2 bad input (with a message naming the problem and
the fix; nothing is written), 3 an internal error (a bug: the message asks
for a report; ``hai-analysis --debug COMMAND`` shows the traceback).
Outputs are written all or nothing, and a lock file beside ``--out`` keeps a
second run from writing to the same place at the same time.
"""

from __future__ import annotations

import json
import sys
from contextlib import ExitStack
from pathlib import Path

import click
import numpy as np

from .. import __version__
from .._atomic import check_not_another_run, check_out_folder, out_lock, staged_folder
from ._common import EXIT_NEGATIVE, HaiGroup, set_output_level
from ._common import emit as _emit
from ._common import fail as _fail
from ._common import OutPath, progress_bar, quiet_option, say
from .._errors import HaiError
from .._input import MAX_HORIZON


def _lock(out_dir) -> ExitStack:
    """Take the lock of ``out_dir`` (refused, exit 2, while another run writes there); release it on exit."""
    held = ExitStack()
    try:
        held.enter_context(out_lock(out_dir))
    except HaiError as exc:
        _fail(exc)
    return held


@click.group(cls=HaiGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="hai-analysis")
@click.option("--verbose", "-v", is_flag=True, help="Log what the command does (and its run time) on standard error.")
@click.option("--debug", is_flag=True, help="As --verbose, and print the traceback of any error.")
def main(verbose: bool, debug: bool) -> None:
    """Certified, simulation-checked stability of human-autonomy interaction.

    Exit codes: 0 success, 1 a negative outcome (not certified, rejected, ended early), 2 bad input,
    3 an internal error (please report it; --debug shows the traceback)."""
    set_output_level(verbose, debug)


def _model_options(fn):
    fn = click.option("--set", "overrides", multiple=True, metavar="NAME=VALUE",
                      help="Override a parameter (e.g. k_p=40) or a setting (e.g. reference_reading=typeset).")(fn)
    fn = click.option("--model", default="search_and_rescue", show_default=True,
                      help="Name of a built-in model (see `hai-analysis models`).")(fn)
    return fn


@main.group(invoke_without_command=True)
@click.option("--json", "as_json", is_flag=True, help="Print the models as JSON.")
@click.pass_context
def models(ctx, as_json) -> None:
    """List the built-in models: parameters, settings, samplers and what can be certified.

    `hai-analysis models check FILE` parses a model file and reports on it."""
    if ctx.invoked_subcommand is not None:
        return
    from ..library import MODELS

    out, lines = [], []
    for m in MODELS.values():
        loop = m.build(m.config_type())
        settings = m.settable_settings(loop)
        out.append({"name": m.name, "description": m.description, "missions": list(m.missions),
                    "parameters": {k: float(v) for k, v in zip(loop.params.names, loop.params.defaults)},
                    "samplers": {s.name: {"tau": s.tau, "timer": s.timer} for s in loop.samplers},
                    "settings": settings, "certify_options": list(m.certify_options), "certifiable": m.certifiable,
                    "hooks": [h for h in ("convergence", "summary_extras", "summary_text", "figure_options",
                                          "certification") if getattr(m, h)]})
        lines.append(f"{m.name}: {m.description}\n  missions: {', '.join(m.missions)}\n  samplers: "
                     + ", ".join(f"{s.name} (tau parameter {s.tau})" for s in loop.samplers) + "\n  parameters:")
        lines += [f"    {line}" for line in loop.params.describe().splitlines()]
        lines.append(f"  settings: {', '.join(settings)}")
        lines.append(f"  certify options: {', '.join(m.certify_options) or 'none'}; certifiable: {m.certifiable}")
    _emit({"models": out}, as_json, "\n".join(lines))


@models.command("check")
@click.argument("path", type=click.Path(dir_okay=False, path_type=Path))
def models_check(path) -> None:
    """Parse the model file PATH (never executed) and report its blocks, samplers and missions."""
    from ..modelfile import check_model

    try:
        if not path.is_file():
            raise click.UsageError(f"model file {str(path)!r} does not exist")
        text = check_model(path)
    except (HaiError, ValueError, OSError) as exc:
        _fail(exc)
    say(text)


@models.command("export")
@click.argument("name")
@click.option("--out", type=OutPath(dir_okay=False, path_type=Path), required=True,
              help="Model file (TOML) to write; an existing file only with --force.")
@click.option("--force", is_flag=True, help="Replace an existing --out file.")
@click.option("--set", "overrides", multiple=True, metavar="NAME=VALUE",
              help="Parameter value to write into the file (settings that change the graph are refused).")
def models_export(name, out, force, overrides) -> None:
    """Write the built-in model NAME as a model file that compiles to the same loop (checked)."""
    import dataclasses

    from .._atomic import atomic_write, check_out_file
    from ..library import parse_overrides, resolve_model
    from ..library import export_model

    try:
        check_out_file(out, force=force)
        spec, config, loop, params = resolve_model(name, parse_overrides(overrides))
        changed = [f.name for f in dataclasses.fields(config)
                   if getattr(config, f.name) != getattr(spec.config_type(), f.name)]
        if changed:
            raise click.UsageError(f"settings {', '.join(changed)} change the model's graph; the shipped model "
                                   f"file is the default configuration: export it and edit the file")
        text = export_model(name, params)
        atomic_write(out, lambda fh: fh.write(text), binary=False)
    except (HaiError, ValueError, OSError) as exc:
        _fail(exc)
    say(f"wrote {out} ({name}, the same loop as the built-in model: fingerprint {loop.fingerprint(params)[:12]})")


@main.command()
@_model_options
@click.option("--mission", default=None, help="Named initial condition (default: the model's first mission; "
              "the paper's example has A, B, C of its Table I).")
@click.option("--tau", type=float, default=None, help="Set every sampler's minimum inter-sample time to TAU [s].")
@click.option("--tau-p", type=float, default=None, help="Minimum inter-sample time of the plant sampler [s].")
@click.option("--tau-c", type=float, default=None, help="Minimum inter-sample time of the commander sampler [s].")
@click.option("--k-p", "k_p", type=float, default=None, help="Agent controller gain [1/s], positive.")
@click.option("--horizon", type=float, default=40.0, show_default=True,
              help=f"Simulated time [s], at most {MAX_HORIZON:g}; every tau at most the horizon.")
@click.option("--jump-order", type=click.Choice(["plant-first", "commander-first"]), default="plant-first",
              show_default=True, help="Order of the two successive jumps when both samplers are due.")
@click.option("--out", "out_dir", type=OutPath(file_okay=False, path_type=Path), default=Path("out/simulate"),
              show_default=True, help="Folder for arc.npz, summary.json and figures.")
@click.option("--no-figures", is_flag=True, help="Do not write figures.")
@click.option("--json", "as_json", is_flag=True, help="Print the summary as JSON.")
@click.option("--force", is_flag=True, help="Write into an --out folder that holds the outputs of another command.")
def simulate(model, overrides, mission, tau, tau_p, tau_c, k_p, horizon, jump_order, out_dir, no_figures, as_json,
             force):
    """Simulate one mission of a built-in model and write the hybrid arc, a summary and figures.

    The outputs are written together into a temporary folder beside --out and then moved into it, so a
    failure leaves the old outputs of --out as they were."""
    from ..library import parse_overrides, resolve_model
    from ..reporting import atomic_write_text, run_figures, run_summary
    from ..simulate import simulate as run

    try:
        if tau is not None and (tau_p is not None or tau_c is not None):
            raise click.UsageError("give either --tau or --tau-p/--tau-c, not both")
        if not 0 < horizon <= MAX_HORIZON:                    # also refuses NaN
            from ..simulate import DEFAULT_MAX_STEP

            cost = (f": {horizon:g} s would be {horizon / DEFAULT_MAX_STEP:.0e} grid points at max_step "
                    f"{DEFAULT_MAX_STEP:g} s, the cap allows {MAX_HORIZON / DEFAULT_MAX_STEP:.0e}"
                    if horizon > MAX_HORIZON else "")
            raise click.UsageError(f"--horizon must be in (0, {MAX_HORIZON:g}] s (the cap bounds the work of one "
                                   f"run{cost}); got {horizon:g}. Fix: give e.g. --horizon 40")
        if k_p is not None and not 0 < k_p < np.inf:
            raise click.UsageError(f"--k-p must be a positive finite gain [1/s] (a gain <= 0 drives the agents away); "
                                   f"got {k_p:g}. Fix: give e.g. --k-p 4 (the paper uses 4 and 40)")
        check_out_folder(out_dir, ("arc.npz", "summary.json"))
        check_not_another_run(out_dir, "simulate", force=force)
        spec, config, loop, params = resolve_model(model, parse_overrides(overrides))
        requested = {name: tau for name in loop.samplers.names} if tau is not None else {"plant": tau_p,
                                                                                          "commander": tau_c}
        for sampler, value in requested.items():
            if value is not None and sampler not in loop.samplers:
                raise click.UsageError(f"{model} has no {sampler} sampler; its samplers: {', '.join(loop.samplers.names)}")
        params.update(loop.tau_overrides({k: v for k, v in requested.items() if v is not None}))
        if k_p is not None:
            if "k_p" not in loop.params:
                raise click.UsageError(f"{model} has no parameter k_p; use --set NAME=VALUE with one of "
                                       f"{', '.join(loop.params.names)}")
            params["k_p"] = k_p
        if "k_p" in params and not 0 < params["k_p"] < np.inf:
            raise click.UsageError(f"k_p must be a positive finite gain [1/s]; got {params['k_p']:g}. Fix: give e.g. "
                                   "--set k_p=4 (the paper uses 4 and 40)")
        for name in loop.samplers.tau_names:
            if name in params and not 0 < params[name] <= horizon:
                raise click.UsageError(f"{name} must be positive and at most the horizon ({horizon:g} s); got "
                                       f"{params[name]:g}. Fix: give 0 < {name} <= --horizon (or a longer "
                                       f"--horizon, at most {MAX_HORIZON:g} s)")
        mission = mission or spec.missions[0]
        if mission not in spec.missions:
            raise click.UsageError(f"unknown mission {mission!r}; {model} has missions {', '.join(spec.missions)}")
        p = loop.param_values(params)
        z0 = spec.initial_state(loop, mission, p)
        if jump_order == "commander-first" and len(loop.samplers) < 2:
            raise click.UsageError(f"{model} has one sampler; --jump-order does not apply")
        system = loop.hybrid if jump_order == "plant-first" else loop.hybrid.with_jump_order((1, 0))
    except (HaiError, ValueError) as exc:
        _fail(exc)
    with _lock(out_dir):              # a second run writing to --out meanwhile is refused
        traj = run(system, z0, (0.0, horizon), params=p)
        summary = run_summary(loop, traj, p, model=model,
                              settings={"mission": mission, "jump_order": jump_order,
                                        **{k: v for k, v in parse_overrides(overrides).items()}},
                              extras=spec.summary_extras)
        try:
            with staged_folder(out_dir, ("arc.npz", "summary.json")) as stage:
                traj.save(stage / "arc.npz")
                files = ["arc.npz", "summary.json"]
                if not no_figures:
                    files += [f.name for f in run_figures(loop, traj, stage, model=model,
                                                          **(spec.figure_options(config) if spec.figure_options
                                                             else {}))]
                summary["files"] = [str(out_dir / f) for f in files]
                atomic_write_text(stage / "summary.json", json.dumps(summary, indent=2, default=float))
        except HaiError as exc:
            _fail(exc)
    counts = ", ".join(f"{k}: {v['count']}" for k, v in summary["samplers"].items())
    text = (f"{model} mission {mission}: {traj.termination.name} at t = {traj.t[-1]:g} s\n"
            f"samples {counts} (periodic at min tau: {summary['periodic_samples_at_min_tau']})\n"
            f"wrote {', '.join(summary['files'])}")
    if spec.summary_text is not None and summary.get("model_facts"):
        text += "\n" + spec.summary_text(summary)
    _emit(summary, as_json, text)
    if not traj.success:
        sys.exit(EXIT_NEGATIVE)


@main.command("check-assumptions")
@_model_options
@click.option("--samples", type=click.IntRange(1, 100000), default=64, show_default=True,
              help="Random sample states around the missions' initial states.")
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True,
              help="Seed of the sample generator (an integer >= 0).")
@click.option("--json", "as_json", is_flag=True, help="Print the report as JSON.")
def check_assumptions_cmd(model, overrides, samples, seed, as_json):
    """Report the paper's Assumptions 1-7, each as holds / fails with evidence and a witness."""
    from ..library import parse_overrides, resolve_model
    from ..loop import check_assumptions

    try:
        spec, _config, loop, params = resolve_model(model, parse_overrides(overrides))
        p = loop.param_values(params)
        points = np.array([spec.initial_state(loop, m, p) for m in spec.missions])
    except (HaiError, ValueError) as exc:
        _fail(exc)
    rep = check_assumptions(loop, points, params=p, n_samples=samples, seed=seed)
    _emit(rep.to_dict(), as_json, str(rep))


@main.command()
@click.option("--out", "out_dir", type=OutPath(file_okay=False, path_type=Path), default=Path("out/paper"),
              show_default=True, help="Folder for the figures and report.json.")
@click.option("--json", "as_json", is_flag=True, help="Print the report as JSON.")
@click.option("--force", is_flag=True, help="Write into an --out folder that holds the outputs of another command.")
@quiet_option
def paper(out_dir, as_json, quiet, force):
    """Reproduce the paper's example: figures 2-7 and its reported numbers side by side.

    Takes about 6 s (measured on 2 cores); the outputs are written together (all or nothing) into --out."""
    from ..reporting import make_figures, paper_report, run_paper_missions
    from ..reporting import atomic_write_text

    try:
        check_out_folder(out_dir, ("report.json",))
        check_not_another_run(out_dir, "paper", force=force)
    except HaiError as exc:
        _fail(exc)
    with _lock(out_dir):
        with progress_bar("paper runs", quiet, as_json, unit="run") as bar:
            runs = run_paper_missions(progress=bar)
        report = paper_report(runs)
        data = report.to_dict()
        try:
            with staged_folder(out_dir, ("report.json",)) as stage:
                with progress_bar("paper figures", quiet, as_json, unit="figure") as bar:
                    figures = make_figures(runs, stage, progress=bar)
                data["figures"] = [str(Path(out_dir) / f.name) for f in figures]
                atomic_write_text(stage / "report.json", json.dumps(data, indent=2, default=float))
        except HaiError as exc:
            _fail(exc)
    _emit(data, as_json, f"{report}\nwrote {len(figures)} figures and report.json to {out_dir}")


from ._certify import register as _register_certify  # noqa: E402
from ._validate import register as _register_validate  # noqa: E402
from ._validate import validate_command as _validate_command  # noqa: E402

_register_validate(main)
_register_certify(main)
main.add_command(_validate_command(), "validate")      # for every certificate kind, after the sweep commands
