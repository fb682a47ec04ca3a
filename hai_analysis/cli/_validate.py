"""Command line, validation part: ``sweep``, ``boundary`` and ``validate``.

Exit codes: 0 success, 1 a validation that failed, 2 bad input (a message names the problem and the
fix; nothing is written), 130 interrupted (Ctrl-C): the finished parts are kept and the same command
resumes from them.

``validate`` (resumable with ``--out``, outputs written together) is built by :func:`validate_command`.
``hai_analysis.cli._certify.register`` still adds its own ``validate`` after this module's commands;
the command line uses this one once it adds ``validate_command()`` instead.
"""

from __future__ import annotations

import json
import math
import os
import sys
import warnings
from contextlib import ExitStack
from pathlib import Path

import click

from .._atomic import check_not_another_run, check_out_folder, staged_folder
from ._common import EXIT_NEGATIVE
from ._common import fail as _fail
from ._common import OutPath, progress_bar, quiet_option, say
from .._errors import HaiError
from .._input import MAX_HORIZON

#: Finest bisection resolution of ``boundary`` [s] (a float bisection cannot go below its spacing).
MIN_TOL = 1e-6


def _check_boundary_options(tau_lo, tau_hi, tol, horizon, certified_tau) -> None:
    if not 0 < horizon <= MAX_HORIZON:
        raise click.UsageError(f"--horizon must be in (0, {MAX_HORIZON:g}] s (the cap bounds the work of one run); "
                               f"got {horizon:g}. Fix: give e.g. --horizon 40")
    if not 0 < tau_lo < tau_hi <= horizon:
        raise click.UsageError(f"need 0 < --tau-lo < --tau-hi <= --horizon; got {tau_lo:g}, {tau_hi:g}, "
                               f"{horizon:g}. Fix: give a search interval inside the simulated time")
    if not MIN_TOL <= tol <= tau_hi - tau_lo:
        raise click.UsageError(f"--tol must be in [{MIN_TOL:g}, --tau-hi - --tau-lo] s; got {tol:g}. Fix: give "
                               "e.g. --tol 0.05")
    if certified_tau is not None and not 0 < certified_tau < math.inf:
        raise click.UsageError(f"--certified-tau must be positive and finite; got {certified_tau:g}. Fix: give the "
                               "tau* of a certificate (hai-analysis certify)")


def _interrupted(what: str) -> None:
    """Ctrl-C: say what is kept and exit with :data:`~hai_analysis.validate._outdir.EXIT_INTERRUPTED` (no traceback)."""
    from ..validate import EXIT_INTERRUPTED

    say(f"interrupted: {what}", err=True)
    sys.exit(EXIT_INTERRUPTED)


def _announcer(bar):
    """Print the cost estimate on standard error where the progress bar is shown (not with --json, --quiet)."""
    def announce(estimate) -> None:
        if bar.shown:
            say(estimate.message(), err=True)

    return announce


def _show_part_warnings(caught, category) -> None:
    """The discarded part files as a line of their own on standard error; other warnings as usual."""
    for w in caught:
        if issubclass(w.category, category):
            say(f"warning: {w.message}", err=True)
        else:
            warnings.showwarning(w.message, w.category, w.filename, w.lineno)


def register(main: click.Group) -> None:
    """Add the validation commands to the CLI group ``main``."""

    @main.command()
    @click.argument("spec", type=click.Path(exists=True, dir_okay=False, path_type=Path))
    @click.option("--scheduler", default=None, metavar="ADDRESS",
                  help="Address of an existing Dask scheduler (tcp://host:port); default: a local cluster.")
    @click.option("--out", "out_dir", type=OutPath(file_okay=False, path_type=Path), default=Path("out/sweep"),
                  show_default=True, help="Folder for runs.parquet, spec.json and the resumable part files.")
    @click.option("--no-progress", is_flag=True, help="Do not show the progress bar (as --quiet).")
    @click.option("--json", "as_json", is_flag=True, help="Print the summary table as JSON.")
    @click.option("--force", is_flag=True, help="Write into an --out folder that holds the outputs of another command.")
    @quiet_option
    def sweep(spec, scheduler, out_dir, no_progress, as_json, quiet, force):
        """Run the sweep described by the TOML file SPEC (resumes an interrupted run in --out).

        SPEC names any built-in model in [model] name (docs/sweeps.md)."""
        from ..validate import SweepSpec, run_sweep
        from ..validate import PartFileWarning
        from ..validate import parts_dir_of
        from ..validate import chunk_plan

        parsed = None
        try:
            parsed = SweepSpec.from_toml(spec)
            check_out_folder(out_dir, ("runs.parquet", "spec.json"))
            check_not_another_run(out_dir, "sweep", force=force)
            with warnings.catch_warnings(record=True) as caught, \
                    progress_bar("sweep", quiet or no_progress, as_json, unit="task") as bar:
                warnings.simplefilter("always", PartFileWarning)
                result = run_sweep(parsed, out_dir, scheduler=scheduler, progress=bar, announce=_announcer(bar))
        except KeyboardInterrupt:
            parts = parts_dir_of(parsed, out_dir) if parsed is not None else None
            done = len(list(parts.glob("*.parquet"))) if parts is not None and parts.is_dir() else 0
            _interrupted(f"{done} of {len(chunk_plan(parsed))} tasks are kept in {parts}; run the same command "
                         "again to resume" if done else "no task had finished; nothing was written")
        except (HaiError, ValueError, OSError) as exc:
            _fail(exc)
        _show_part_warnings(caught, PartFileWarning)
        summary = result.summary()
        if as_json:
            say(summary.to_json(orient="records", indent=1))
        else:
            say(summary.to_string())
            say(f"{len(result.table)} runs in {out_dir / 'runs.parquet'}")

    @main.command()
    @click.option("--model", default=None, help="Built-in model (see `hai-analysis models`); default: the first "
                  "one listed there, the paper's example.")
    @click.option("--set", "overrides", multiple=True, metavar="NAME=VALUE", help="Parameter or setting override.")
    @click.option("--mission", "missions", multiple=True, help="Missions whose initial states are used (default all).")
    @click.option("--sampler", type=click.Choice(["both", "plant", "commander"]), default="both", show_default=True,
                  help="Which sampler's tau is varied (both: every sampler of the model at the same tau).")
    @click.option("--tau-lo", type=float, default=0.1, show_default=True, help="Lower end of the search [s].")
    @click.option("--tau-hi", type=float, default=20.0, show_default=True, help="Upper end of the search [s].")
    @click.option("--tol", type=float, default=0.05, show_default=True, help="Bisection resolution [s].")
    @click.option("--horizon", type=float, default=40.0, show_default=True, help="Simulated time per run [s].")
    @click.option("--certified-tau", type=float, default=None, help="Certified tau* for the conservatism ratio.")
    @click.option("--out", "out_dir", type=OutPath(file_okay=False, path_type=Path), default=Path("out/boundary"),
                  show_default=True, help="Folder for boundary.csv and boundary.png.")
    @click.option("--json", "as_json", is_flag=True, help="Print the result as JSON.")
    @click.option("--force", is_flag=True, help="Write into an --out folder that holds the outputs of another command.")
    @quiet_option
    def boundary(model, overrides, missions, sampler, tau_lo, tau_hi, tol, horizon, certified_tau, out_dir, as_json,
                 force, quiet):
        """Empirical stability boundary: the largest tau at which simulations still converge.

        Convergence is the model's criterion (its registry hook, else the distance to its operating point)."""
        from contextlib import ExitStack

        from .._atomic import atomic_write, out_lock
        from ..library import MODELS, parse_overrides, resolve_model
        from ..validate import empirical_boundary, model_convergence

        files = ("boundary.csv", "boundary.png")
        held = ExitStack()
        with held:
            try:
                _check_boundary_options(tau_lo, tau_hi, tol, horizon, certified_tau)
                check_out_folder(out_dir, files)
                check_not_another_run(out_dir, "boundary", force=force)
                held.enter_context(out_lock(out_dir))    # a second run writing --out is refused until this ends
                model = model if model is not None else next(iter(MODELS))
                spec, _config, loop, params = resolve_model(model, parse_overrides(overrides))
                chosen = list(missions) or list(spec.missions)
                unknown = [m for m in chosen if m not in spec.missions]
                if unknown:
                    raise click.UsageError(f"unknown mission(s) {unknown}; {model} has {', '.join(spec.missions)} "
                                           "(names exactly as listed)")
                if len(set(chosen)) != len(chosen):
                    raise click.UsageError(f"a mission is given twice in {chosen}; give each --mission once")
                criterion = model_convergence(spec, loop, params)
                with progress_bar("boundary", quiet, as_json, unit="run") as bar:
                    res = empirical_boundary(loop, chosen, sampler=sampler, params=params, tau_lo=tau_lo, tau_hi=tau_hi,
                                             tol=tol, horizon=horizon, certified_tau=certified_tau,
                                             initial_state=spec.initial_state, criterion=criterion, progress=bar)
            except (HaiError, ValueError) as exc:
                _fail(exc)
            table = res.to_pandas()
            import matplotlib

            matplotlib.use("Agg", force=False)
            fig = res.plot()["axes"].figure
            try:
                with staged_folder(out_dir, files) as stage:
                    atomic_write(stage / files[0], lambda fh: table.to_csv(fh, index=False), binary=False)
                    atomic_write(stage / files[1], lambda fh: fig.savefig(fh, format="png", dpi=120))
            except HaiError as exc:
                _fail(exc)
            data = {"model": model, "sampler": sampler, "tau_parameters": list(res.tau_params), "missions": chosen,
                    "metric": res.metric, "threshold": res.threshold,
                    "tau": res.tau, "bracket": list(res.bracket), "monotone": res.monotone, "status": res.status,
                    "certified_tau": certified_tau, "conservatism_ratio": res.conservatism_ratio}
            text = (f"{model}: empirical boundary tau = {res.tau} s (bracket {res.bracket}; varied "
                    f"{', '.join(res.tau_params)}); {res.status}"
                    + (f"; conservatism ratio tau_emp / tau* = {res.conservatism_ratio:.3g}" if certified_tau else ""))
            say(json.dumps(data, indent=1, default=float) if as_json else text)


#: Files ``validate --out`` writes (together: into a temporary folder beside --out, then moved).
VALIDATE_FILES = ("arcs.csv", "validation.json", "U.png")


def validate_command() -> click.Command:
    """The ``validate`` command: hold a certificate against simulated arcs, resumable with ``--out``.

    Returns
    -------
    click.Command
    """

    @click.command("validate")
    @click.argument("cert", type=click.Path(exists=True, dir_okay=False, path_type=Path))
    @click.argument("model", required=False)
    @click.option("--runs", type=click.IntRange(1, 10 ** 6), default=1000, show_default=True, help="Number of arcs.")
    @click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True,
                  help="Seed of initial states and periods (an integer >= 0).")
    @click.option("--horizon", type=float, default=None,
                  help="Simulated time per arc [s]; default 8 s (small gain), max(8 s, 5 tau*) (two timers).")
    @click.option("--falsify", "budget", type=click.IntRange(0, 10 ** 5), default=40, show_default=True,
                  help="Simulations spent by the falsification search (0: none).")
    @click.option("--out", "out_dir", type=OutPath(file_okay=False, path_type=Path), default=None,
                  help="Folder for arcs.csv, validation.json and U.png (written together); finished batches of "
                       "arcs are kept there until then, so an interrupted run resumes.")
    @click.option("--json", "as_json", is_flag=True, help="Print the report as JSON.")
    @click.option("--force", is_flag=True, help="Write into an --out folder that holds the outputs of another command.")
    @click.option("--skip-verify", is_flag=True,
                  help="Validate without verifying the certificate first (for experts: the report says so).")
    @quiet_option
    def validate(cert, model, runs, seed, horizon, budget, out_dir, as_json, force, skip_verify, quiet):
        """Hold the certificate CERT against simulated arcs, then try to falsify it.

        MODEL: a linear loop file for certificates of loop files (intervals in (0, tau*]; --horizon and
        --falsify do not apply); for built-in models it is optional (rebuilt from the certificate).
        With --out, an interrupted run (Ctrl-C, a killed process) resumes when the same command is run again.
        The certificate is verified first (as by ``verify``); one that verify rejects is refused."""
        from .._atomic import atomic_write
        from ._models import model_of, rebuilt as _rebuilt, verification
        from ..certify import load_certificate
        from ..validate import falsify_certificate, validate_any
        from ..validate import ARC_BATCH
        from ..validate import VALIDATION_HORIZON
        from ..validate import PartFileWarning, folder_lock, remove_if_empty, remove_parts
        from ..validate import validation_parts

        parts = None
        caught = []
        try:
            if horizon is not None and not 0 < horizon <= MAX_HORIZON:
                raise click.UsageError(f"--horizon must be in (0, {MAX_HORIZON:g}] s (the cap bounds the work of one "
                                       f"arc); got {horizon:g}. Fix: give e.g. --horizon 8")
            c = load_certificate(cert)
            lin, model_file = model_of(cert, c, model)
            verified = None if skip_verify else verification(cert, c, model, seed)
            if verified is not None and not verified.accepted:
                bad = next(k for k in verified.checks if not k.passed)
                raise click.UsageError(f"{cert} does not verify (check '{bad.name}': {bad.detail}); a certificate "
                                       f"that verify rejects proves nothing to validate. Fix: run 'hai-analysis "
                                       f"verify {cert}' for every check, or give --skip-verify to simulate anyway")
            two = getattr(c, "kind", "") == "two-block-small-gain"
            budget = budget if two else 0
            if out_dir is not None:
                check_out_folder(out_dir, VALIDATE_FILES)
                check_not_another_run(out_dir, "validate", force=force)
            with ExitStack() as stack:
                if out_dir is not None:
                    made = [p for p in (out_dir, *out_dir.parents) if not os.path.lexists(p)]
                    out_dir.mkdir(parents=True, exist_ok=True)
                    leftovers = list(made)                # removed at the end if empty (parts first)
                    stack.callback(remove_if_empty, leftovers)
                    stack.enter_context(folder_lock(out_dir, "validation"))
                    parts = validation_parts(c, out_dir, runs=runs, seed=seed, horizon=horizon, linear_loop=lin,
                                             model_file=model_file)
                    leftovers.insert(0, parts.folder)
                bar = stack.enter_context(progress_bar("validate", quiet, as_json, unit="arc"))
                announce = _announcer(bar)
                caught = stack.enter_context(warnings.catch_warnings(record=True))
                warnings.simplefilter("always", PartFileWarning)
                report = validate_any(c, lin, runs=runs, seed=seed, horizon=horizon, model_file=model_file,
                                      progress=bar, parts=parts,
                                      announce=lambda est: announce(est.plus(budget, "falsification simulations")))
                data = report.to_dict()
                data["verification"] = ("skipped (--skip-verify)" if verified is None
                                        else f"accepted ({len(verified.checks)} checks)")
                if budget:
                    loop_pb = _rebuilt(c, model) if model_file else (None, None)
                    data["falsification"] = falsify_certificate(c, *loop_pb, budget=budget, seed=seed,
                                                                horizon=horizon or VALIDATION_HORIZON)
                    if not data["falsification"]["broken"]:
                        data["falsification"].pop("z0", None)     # the witness state matters only when broken
                if out_dir is not None:
                    table = report.to_pandas()
                    import matplotlib

                    matplotlib.use("Agg", force=False)
                    fig = report.plot()["axes"].figure
                    with staged_folder(out_dir, VALIDATE_FILES) as stage:
                        atomic_write(stage / "arcs.csv", lambda fh: table.to_csv(fh, index=False), binary=False)
                        atomic_write(stage / "validation.json",
                                     lambda fh: fh.write(json.dumps(data, indent=1, default=float)), binary=False)
                        atomic_write(stage / "U.png", lambda fh: fig.savefig(fh, format="png", dpi=120))
                    remove_parts(parts.folder)            # published: the parts have done their work
        except KeyboardInterrupt:
            kept = len(list(parts.folder.glob("arcs-*.json"))) if parts is not None and parts.folder.is_dir() else 0
            _interrupted(f"{min(runs, kept * ARC_BATCH)} of {runs} arcs are kept in {parts.folder}; run the same "
                         "command again to resume" if kept else "nothing was written")
        except (HaiError, ValueError, ArithmeticError) as exc:
            _fail(exc)
        _show_part_warnings(caught, PartFileWarning)
        text = report.summary() + f"\nverification before validation: {data['verification']}"
        if budget:
            f = data["falsification"]
            text += (f"\nfalsification ({f['evaluations']} simulations): best violation {f['violation']:.3e} "
                     f"({'BROKEN' if f['broken'] else 'not broken'})")
        say(json.dumps(data, indent=1, default=float) if as_json else text)
        if not report.passed or (budget and data["falsification"]["broken"]):
            sys.exit(EXIT_NEGATIVE)

    return validate
