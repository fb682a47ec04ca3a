"""Command line, validation part: ``sweep`` and ``boundary``.

Exit codes: 0 success, 2 bad input (a message names the problem and the fix).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import click

from ._cli_common import EXIT_NEGATIVE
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
        """Run the sweep described by the TOML file SPEC (resumes an interrupted run in --out)."""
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
    @click.argument("cert", type=click.Path(exists=True, dir_okay=False, path_type=Path))
    @click.argument("model")
    @click.option("--runs", type=click.IntRange(1, 10 ** 6), default=1000, show_default=True, help="Number of arcs.")
    @click.option("--seed", type=int, default=0, show_default=True, help="Seed of initial states and periods.")
    @click.option("--horizon", type=float, default=8.0, show_default=True, help="Simulated time per arc [s].")
    @click.option("--falsify", "budget", type=click.IntRange(0, 10 ** 5), default=40, show_default=True,
                  help="Simulations spent by the falsification search (0: none).")
    @click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path), default=None,
                  help="Folder for arcs.csv, validation.json and U.png.")
    @click.option("--json", "as_json", is_flag=True, help="Print the report as JSON.")
    def validate(cert, model, runs, seed, horizon, budget, out_dir, as_json):
        """Hold the certificate CERT of MODEL against simulated arcs, then try to falsify it.

        MODEL is search_and_rescue (two-sampler certificates) or a linear loop file (closed-form and tight
        certificates: intervals in (0, tau*]; --horizon and --falsify do not apply)."""
        from ._atomic import atomic_write
        from .certify import SmallGainCertificate
        from .validate import falsify_certificate, validate_certificate

        try:
            if not horizon > 0:
                raise click.UsageError(f"--horizon must be positive; got {horizon}")
            if Path(model).suffix.lower() in (".json", ".toml"):       # a linear loop given as data
                from .certify import Certificate, LinearLoop
                from .validate import validate_linear_certificate

                if not Path(model).is_file():
                    raise click.UsageError(f"model file {model!r} does not exist")
                report = validate_linear_certificate(Certificate.load(cert), LinearLoop.from_file(model),
                                                     runs=runs, seed=seed)
                budget = 0
            elif model == "search_and_rescue":
                c = SmallGainCertificate.load(cert)
                if c.model.get("name") != model:
                    raise click.UsageError(f"{cert} is a certificate of {c.model.get('name')!r}, not of {model!r}")
                report = validate_certificate(c, runs=runs, seed=seed, horizon=horizon)
            else:
                raise click.UsageError(f"unknown model {model!r}: give 'search_and_rescue' or a .json/.toml loop file")
            data = report.to_dict()
            if budget:
                data["falsification"] = falsify_certificate(c, budget=budget, seed=seed, horizon=horizon)
                if not data["falsification"]["broken"]:
                    data["falsification"].pop("z0", None)     # the witness state matters only when broken
        except (HaiError, ValueError) as exc:
            _fail(exc)
        if out_dir is not None:
            out_dir.mkdir(parents=True, exist_ok=True)
            table = report.to_pandas()
            atomic_write(out_dir / "arcs.csv", lambda fh: table.to_csv(fh, index=False), binary=False)
            atomic_write(out_dir / "validation.json", lambda fh: fh.write(json.dumps(data, indent=1, default=float)),
                         binary=False)
            import matplotlib

            matplotlib.use("Agg", force=False)
            fig = report.plot()["axes"].figure
            atomic_write(out_dir / "U.png", lambda fh: fig.savefig(fh, format="png", dpi=120))
        text = report.summary()
        if budget:
            f = data["falsification"]
            text += (f"\nfalsification ({f['evaluations']} simulations): best violation {f['violation']:.3e} "
                     f"({'BROKEN' if f['broken'] else 'not broken'})")
        click.echo(json.dumps(data, indent=1, default=float) if as_json else text)
        if not report.passed or (budget and data["falsification"]["broken"]):
            sys.exit(EXIT_NEGATIVE)

    @main.command()
    @click.option("--model", default="search_and_rescue", show_default=True, help="Built-in model.")
    @click.option("--set", "overrides", multiple=True, metavar="NAME=VALUE", help="Parameter or setting override.")
    @click.option("--mission", "missions", multiple=True, help="Missions whose initial states are used (default all).")
    @click.option("--sampler", type=click.Choice(["both", "plant", "commander"]), default="both", show_default=True,
                  help="Which tau is varied (both: tau_p = tau_c).")
    @click.option("--tau-lo", type=float, default=0.1, show_default=True, help="Lower end of the search [s].")
    @click.option("--tau-hi", type=float, default=20.0, show_default=True, help="Upper end of the search [s].")
    @click.option("--tol", type=float, default=0.05, show_default=True, help="Bisection resolution [s].")
    @click.option("--horizon", type=float, default=40.0, show_default=True, help="Simulated time per run [s].")
    @click.option("--certified-tau", type=float, default=None, help="Certified tau* for the conservatism ratio.")
    @click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path), default=Path("out/boundary"),
                  show_default=True, help="Folder for boundary.csv and boundary.png.")
    @click.option("--json", "as_json", is_flag=True, help="Print the result as JSON.")
    def boundary(model, overrides, missions, sampler, tau_lo, tau_hi, tol, horizon, certified_tau, out_dir, as_json):
        """Empirical stability boundary: the largest tau at which simulations still converge."""
        from ._atomic import atomic_write
        from .library import parse_overrides, resolve_model
        from .validate import empirical_boundary

        try:
            if not 0 < tau_lo < tau_hi:
                raise click.UsageError(f"need 0 < --tau-lo < --tau-hi; got {tau_lo}, {tau_hi}")
            if certified_tau is not None and not certified_tau > 0:
                raise click.UsageError(f"--certified-tau must be positive; got {certified_tau}")
            spec, _config, loop, params = resolve_model(model, parse_overrides(overrides))
            chosen = [m.upper() for m in missions] or list(spec.missions)
            unknown = set(chosen) - set(spec.missions)
            if unknown:
                raise click.UsageError(f"unknown mission(s) {sorted(unknown)}; {model} has {', '.join(spec.missions)}")
            res = empirical_boundary(loop, chosen, sampler=sampler, params=params, tau_lo=tau_lo, tau_hi=tau_hi,
                                     tol=tol, horizon=horizon, certified_tau=certified_tau)
        except (HaiError, ValueError) as exc:
            _fail(exc)
        out_dir.mkdir(parents=True, exist_ok=True)
        table = res.to_pandas()
        atomic_write(out_dir / "boundary.csv", lambda fh: table.to_csv(fh, index=False), binary=False)
        import matplotlib

        matplotlib.use("Agg", force=False)
        fig = res.plot()["axes"].figure
        atomic_write(out_dir / "boundary.png", lambda fh: fig.savefig(fh, format="png", dpi=120))
        data = {"tau": res.tau, "bracket": list(res.bracket), "monotone": res.monotone, "status": res.status,
                "certified_tau": certified_tau, "conservatism_ratio": res.conservatism_ratio}
        text = (f"empirical boundary tau = {res.tau} s (bracket {res.bracket}); {res.status}"
                + (f"; conservatism ratio tau_emp / tau* = {res.conservatism_ratio:.3g}" if certified_tau else ""))
        click.echo(json.dumps(data, indent=1, default=float) if as_json else text)
