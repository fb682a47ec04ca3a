"""Command line, validation part: ``sweep`` and ``boundary`` (``validate`` lives with the certificate commands).

Exit codes: 0 success, 2 bad input (a message names the problem and the fix).
"""

from __future__ import annotations

import json
from pathlib import Path

import click

from ._cli_common import fail as _fail
from ._errors import HaiError




def register(main: click.Group) -> None:
    """Add the validation commands to the CLI group ``main``."""

    @main.command()
    @click.argument("spec", type=click.Path(exists=True, dir_okay=False, path_type=Path))
    @click.option("--scheduler", default=None, metavar="ADDRESS",
                  help="Address of an existing Dask scheduler (tcp://host:port); default: a local cluster.")
    @click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path), default=Path("out/sweep"),
                  show_default=True, help="Folder for runs.parquet, spec.json and the resumable part files.")
    @click.option("--no-progress", is_flag=True, help="Do not show the progress bar.")
    @click.option("--json", "as_json", is_flag=True, help="Print the summary table as JSON.")
    def sweep(spec, scheduler, out_dir, no_progress, as_json):
        """Run the sweep described by the TOML file SPEC (resumes an interrupted run in --out).

        SPEC names any built-in model in [model] name (docs/sweeps.md)."""
        from .validate import SweepSpec, run_sweep

        try:
            parsed = SweepSpec.from_toml(spec)
            result = run_sweep(parsed, out_dir, scheduler=scheduler, progress=not no_progress)
        except (HaiError, ValueError, OSError) as exc:
            _fail(exc)
        summary = result.summary()
        if as_json:
            click.echo(summary.to_json(orient="records", indent=1))
        else:
            click.echo(summary.to_string())
            click.echo(f"{len(result.table)} runs in {out_dir / 'runs.parquet'}")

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
    @click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path), default=Path("out/boundary"),
                  show_default=True, help="Folder for boundary.csv and boundary.png.")
    @click.option("--json", "as_json", is_flag=True, help="Print the result as JSON.")
    def boundary(model, overrides, missions, sampler, tau_lo, tau_hi, tol, horizon, certified_tau, out_dir, as_json):
        """Empirical stability boundary: the largest tau at which simulations still converge.

        Convergence is the model's criterion (its registry hook, else the distance to its operating point)."""
        from ._atomic import atomic_write
        from .library import MODELS, parse_overrides, resolve_model
        from .validate import empirical_boundary, model_convergence

        try:
            if not 0 < tau_lo < tau_hi:
                raise click.UsageError(f"need 0 < --tau-lo < --tau-hi; got {tau_lo}, {tau_hi}")
            if certified_tau is not None and not certified_tau > 0:
                raise click.UsageError(f"--certified-tau must be positive; got {certified_tau}")
            model = model if model is not None else next(iter(MODELS))
            spec, _config, loop, params = resolve_model(model, parse_overrides(overrides))
            chosen = list(missions) or list(spec.missions)
            unknown = [m for m in chosen if m not in spec.missions]
            if unknown:
                raise click.UsageError(f"unknown mission(s) {unknown}; {model} has {', '.join(spec.missions)}")
            res = empirical_boundary(loop, chosen, sampler=sampler, params=params, tau_lo=tau_lo, tau_hi=tau_hi,
                                     tol=tol, horizon=horizon, certified_tau=certified_tau,
                                     initial_state=spec.initial_state, criterion=model_convergence(spec, loop, params))
        except (HaiError, ValueError) as exc:
            _fail(exc)
        out_dir.mkdir(parents=True, exist_ok=True)
        table = res.to_pandas()
        atomic_write(out_dir / "boundary.csv", lambda fh: table.to_csv(fh, index=False), binary=False)
        import matplotlib

        matplotlib.use("Agg", force=False)
        fig = res.plot()["axes"].figure
        atomic_write(out_dir / "boundary.png", lambda fh: fig.savefig(fh, format="png", dpi=120))
        data = {"model": model, "sampler": sampler, "tau_parameters": list(res.tau_params), "missions": chosen,
                "metric": res.metric, "threshold": res.threshold,
                "tau": res.tau, "bracket": list(res.bracket), "monotone": res.monotone, "status": res.status,
                "certified_tau": certified_tau, "conservatism_ratio": res.conservatism_ratio}
        text = (f"{model}: empirical boundary tau = {res.tau} s (bracket {res.bracket}; varied "
                f"{', '.join(res.tau_params)}); {res.status}"
                + (f"; conservatism ratio tau_emp / tau* = {res.conservatism_ratio:.3g}" if certified_tau else ""))
        click.echo(json.dumps(data, indent=1, default=float) if as_json else text)
