"""Command line, certificate part: ``certify``, ``tau-bounds``, ``verify``, ``validate``.

MODEL is the name of a built-in model (``hai-analysis models``) or the path
of a data file (JSON or TOML) describing a linear sampled-data loop with keys
``A``, ``B``, ``K`` (and optionally ``C``, ``name``): data only, nothing is
imported or evaluated.  Every built-in model goes through the general
pipeline with its registered hooks; no command branches on a model's name.
Exit codes: 0 certified / accepted / passed, 1 not certified / rejected /
failed, 2 bad input, 3 an internal error.  A requested tau must be finite,
positive and at most :data:`hai_analysis._input.MAX_TAU`; ``--out`` is locked
(:func:`hai_analysis._atomic.out_lock`) while the command runs.
"""

from __future__ import annotations

import sys
from pathlib import Path

import click

from ._common import EXIT_NEGATIVE
from ._common import emit as _emit
from ._common import exit_status
from ._common import fail as _fail
from ._common import OutPath, progress_bar, quiet_option, say
from ._models import is_file_model as _is_file_model
from ._models import is_model_file as _is_model_file
from ._models import linear as _linear
from .._errors import HaiError
from .._input import MAX_TAU, strict_number


def _check_tau(value: float, option: str = "--tau") -> None:
    """Refuse a requested tau that is not a finite number in (0, MAX_TAU] (NaN included)."""
    if not 0 < value <= MAX_TAU:
        raise click.UsageError(f"{option} must be a positive, finite minimum inter-sample time in (0, {MAX_TAU:g}] "
                               f"s; got {value:g}. Fix: give e.g. {option} 0.1")


#: Estimated CPU time [s] above which the cost of a loop-file certification is printed before it starts.
COST_NOTE_CPU_S = 60.0


def _check_cost(lin, methods, max_memory: str | None, quiet: bool, as_json: bool) -> None:
    """Before any solve on a loop file: refuse (exit 2) when a method's estimated peak memory exceeds
    ``--max-memory`` (default: the memory available now), naming the estimate; print the estimate of a long run."""
    from ..certify import available_memory, estimate_linear_cost, format_bytes, parse_memory

    try:
        limit = available_memory() if max_memory is None else parse_memory(max_memory)
    except ValueError as exc:
        raise click.UsageError(f"--max-memory: {exc}") from None
    what = "--max-memory " + (format_bytes(limit) if max_memory is not None else
                              f"(default: {format_bytes(limit)}, the memory available on this machine now)")
    for m in methods:
        if m == "tight":
            continue                       # its own size limit (TIGHT_MAX_ROWS) and note (_large_loop_note)
        est = estimate_linear_cost(lin.n_states, m)
        if est.memory_bytes > limit:
            raise click.UsageError(
                f"{lin.name}: the {m} method needs {est.summary()}, above {what}. Fix: a loop with fewer states, "
                f"another --method (closed-form needs {estimate_linear_cost(lin.n_states, 'closed-form').summary()}),"
                " a machine with more memory, or a larger --max-memory if you know the estimate is too high")
        if est.cpu_seconds > COST_NOTE_CPU_S and not (quiet or as_json):
            say(f"note: {lin.name}, {m} method: {est.summary()}", err=True)


def _large_loop_note(lin, methods, quiet: bool, as_json: bool) -> None:
    """Tell the user before a tight solve on a coarse grid (above 24 reduced rows) that it takes minutes."""
    if quiet or as_json or "tight" not in methods:
        return
    from ..certify import TIGHT_FULL_GRID_MAX_ROWS, TIGHT_MAX_ROWS, default_segments, reduced_rows

    rows = reduced_rows(lin)
    if TIGHT_FULL_GRID_MAX_ROWS < rows <= TIGHT_MAX_ROWS:
        say(f"note: the tight method's SDP for {lin.name} has {rows} rows (above {TIGHT_FULL_GRID_MAX_ROWS}): "
                   f"P(eta) on {default_segments(rows)} segments; each solve takes about a minute (30 states: "
                   "7.5 minutes in all on a 2-core machine)", err=True)


def _requested(loop, tau, tau_p, tau_c):
    """``{sampler name: tau}`` from --tau / --tau-p / --tau-c, checked against the loop's samplers."""
    if tau is not None and (tau_p is not None or tau_c is not None):
        raise click.UsageError("give either --tau or --tau-p/--tau-c, not both")
    if tau is not None:
        req = {name: tau for name in loop.samplers.names}
    else:
        req = {k: v for k, v in (("plant", tau_p), ("commander", tau_c)) if v is not None}
        if req and set(req) != set(loop.samplers.names):
            raise click.UsageError(f"give both --tau-p and --tau-c (or --tau) for {loop.name}'s samplers "
                                   f"{', '.join(loop.samplers.names)}")
    for name, v in req.items():
        _check_tau(v, "--tau" if tau is not None else {"plant": "--tau-p", "commander": "--tau-c"}[name])
    return req or None


def _options(spec, items, manifold, no_hooks):
    from ..library import parse_overrides

    opts = dict(parse_overrides(items))
    if manifold is not None:
        opts["manifold"] = manifold
    if no_hooks:
        opts["hooks"] = False
    typed = {}
    for k, v in opts.items():
        if isinstance(v, str) and v.lower() in ("true", "false"):
            v = v.lower() == "true"
        elif isinstance(v, str) and strict_number(v) is not None:
            v = strict_number(v)
        typed[k] = v
    unknown = set(typed) - set(spec.certify_options)
    if unknown:
        raise click.UsageError(f"{spec.name} has no certify option(s) {sorted(unknown)}; its options: "
                               f"{', '.join(spec.certify_options) or 'none'}")
    return typed


def _builtin(model, overrides, mode, items, manifold, no_hooks, region, tau, tau_p, tau_c):
    from ..library import MODELS, builtin_problem, parse_overrides, resolve_model

    if model not in MODELS and not _is_model_file(model):
        raise click.UsageError(f"unknown model {model!r}: give a built-in model ({', '.join(MODELS)}), a model file or a "
                               ".json/.toml loop file")
    spec, config, loop, params = resolve_model(model, parse_overrides(overrides))
    taus = _requested(loop, tau, tau_p, tau_c)
    return builtin_problem(spec, config, params, _options(spec, items, manifold, no_hooks), mode=mode, taus=taus,
                           region_radius=region)


def _certify_options(fn):
    for opt in reversed([
        click.option("--mode", type=click.Choice(["design", "check"]), default="design", show_default=True,
                     help="design: search V_i and derive the trigger; check: keep the model's own trigger functions."),
        click.option("--method", type=click.Choice(["auto", *ONE_SAMPLER_METHODS, *TWO_SAMPLER_METHODS]),
                     default="auto", show_default=True,
                     help="auto: the best method for the model (one sampler: lifted; two samplers: small-gain, "
                          "then two-timer where small gain does not certify; the certificate lists both). "
                          "One sampler (loop file or built-in): lifted, tight or closed-form. Two samplers: "
                          "small-gain, or two-timer (one Lyapunov function of both timers). A method that does not "
                          "apply to the model is refused."),
        click.option("--manifold", default=None, help="Shorthand for --option manifold=NAME (models that have it)."),
        click.option("--option", "items", multiple=True, metavar="NAME=VALUE",
                     help="A certify option of the model (see `hai-analysis models --json`)."),
        click.option("--no-hooks", is_flag=True, help="Ignore the model's hooks: dense blocks, interval bounds."),
        click.option("--region-radius", type=float, default=None, help="Radius of the certified region."),
        click.option("--set", "overrides", multiple=True, metavar="NAME=VALUE", help="Parameter or setting override."),
        click.option("--max-memory", default=None, metavar="SIZE",
                     help="Loop files: refuse before any solve when the estimated peak memory exceeds SIZE (e.g. "
                          "8G; default: the memory this machine has available)."),
    ]):
        fn = opt(fn)
    return fn


#: Methods of one-sampler loops (linear, ZOH), best first; and of two-sampler loops, the default first.
ONE_SAMPLER_METHODS = ("lifted", "tight", "closed-form")
TWO_SAMPLER_METHODS = ("small-gain", "two-timer")


def resolve_method(method: str, samplers: int, name: str) -> str:
    """The method to run for a loop with ``samplers`` samplers: ``auto`` becomes the best that applies; an explicit
    method that does not apply is a usage error (exit 2) naming what does, never silently replaced."""
    methods = ONE_SAMPLER_METHODS if samplers == 1 else TWO_SAMPLER_METHODS
    if method == "auto":
        return methods[0] if samplers == 1 else "auto"      # two samplers: certify_auto (small gain, two-timer)
    if method not in methods:
        kind = "one sampler" if samplers == 1 else f"{samplers} samplers"
        raise click.UsageError(f"--method {method} does not apply to {name}, which has {kind}. Fix: use one of "
                               f"{', '.join(methods)}, or leave --method out (auto: {methods[0]})")
    return method


def _methods(method: str) -> tuple[str, ...]:
    """Methods ``tau-bounds`` computes for one sampler: closed form and tight always, the chosen one too."""
    return ("closed-form", "tight") + ((method,) if method not in ("closed-form", "tight") else ())


#: Upper end of --tau-hi (s): the search bracket of the tau bisection.
MAX_TAU_HI = 1.0e4


def _search_settings(method: str, front: bool, tau_hi, front_grid):
    """CertifySettings from the CLI: the linear method (one sampler), the front, the bracket and front grid."""
    from ..certify import CertifySettings

    kw = {"front": front}
    if method in ONE_SAMPLER_METHODS:
        kw["linear_method"] = method
    if tau_hi is not None:
        if not 0 < tau_hi <= MAX_TAU_HI:
            raise click.UsageError(f"--tau-hi must be in (0, {MAX_TAU_HI:g}] s; got {tau_hi}")
        kw["tau_hi"] = float(tau_hi)
    if front_grid is not None:
        try:
            grid = tuple(float(x) for x in front_grid.split(","))
        except ValueError:
            raise click.UsageError(f"--front-grid must be comma-separated taus in seconds, e.g. 0.1,0.5,1; got "
                                   f"{front_grid!r}") from None
        if not grid or not all(0 < g <= MAX_TAU_HI for g in grid) or len(grid) > 64:
            raise click.UsageError(f"--front-grid needs 1 to 64 taus in (0, {MAX_TAU_HI:g}] s; got {front_grid!r}")
        kw["front_grid"] = grid
    return CertifySettings(**kw)


def _run_model(method: str, loop, problem, settings, bar):
    """The general pipeline (small gain for two samplers), the two-timer certificate (``--method two-timer``), or
    for two samplers with ``auto`` :func:`~hai_analysis.certify.certify_auto` (small gain, then two-timer)."""
    from ..certify import certify, certify_auto, certify_two_timer

    if method == "two-timer":
        return certify_two_timer(loop, problem, settings, progress=bar)
    if method == "auto" and len(loop.samplers) == 2:
        return certify_auto(loop, problem, settings, progress=bar)
    return certify(loop, problem, settings, progress=bar)


def register(main: click.Group) -> None:
    """Add the certificate commands to the CLI group ``main``."""

    @main.command()
    @click.argument("model")
    @_certify_options
    @click.option("--tau", type=float, default=None, help="Check this tau for every sampler [s].")
    @click.option("--tau-p", type=float, default=None, help="Requested tau of the plant sampler [s].")
    @click.option("--tau-c", type=float, default=None, help="Requested tau of the commander sampler [s].")
    @click.option("--out", type=OutPath(dir_okay=False, path_type=Path), default=None,
                  help="Write the certificate (JSON) here; an existing file only with --force.")
    @click.option("--force", is_flag=True, help="Replace an existing --out file.")
    @click.option("--json", "as_json", is_flag=True, help="Print the certificate as JSON.")
    @click.option("--no-front", is_flag=True, help="Skip the (tau_p, tau_c) trade-off front (two samplers).")
    @click.option("--tau-hi", type=float, default=None,
                  help="Upper end of the tau search [s] (default: CertifySettings.tau_hi, 8 s).")
    @click.option("--front-grid", default=None, metavar="T1,T2,...",
                  help="tau_p values of the trade-off front [s] (default 0.1,0.25,0.5,0.75,1,1.5,2); the "
                       "largest tau_c of each is found by its own bisection on the search bracket.")
    @click.option("--max-rate", is_flag=True,
                  help="Linear loop, --method lifted: maximise the certified decay rate at the tau found (or --tau).")
    @quiet_option
    def certify(model, mode, method, manifold, items, no_hooks, region_radius, overrides, max_memory, tau, tau_p,
                tau_c, out, force, as_json, no_front, tau_hi, front_grid, max_rate, quiet):
        """Certify MODEL: tau bounds with a checkable certificate, or 'not certified' and why."""
        from contextlib import ExitStack

        from .._atomic import check_out_file, out_lock
        from ..certify import certify_linear

        try:
            for value, option in ((tau, "--tau"), (tau_p, "--tau-p"), (tau_c, "--tau-c")):
                if value is not None:
                    _check_tau(value, option)
            if region_radius is not None and not 0 < region_radius < float("inf"):
                raise click.UsageError(f"--region-radius must be a positive finite radius; got {region_radius}")
            if out is not None:
                check_out_file(out, force=force)         # before any work
            settings = _search_settings(method, not no_front, tau_hi, front_grid)
            with ExitStack() as held, progress_bar("certify", quiet, as_json) as bar:
                if out is not None:
                    held.enter_context(out_lock(out))    # a second run writing --out is refused until this ends
                if _is_file_model(model):
                    if tau is None and (tau_p is not None or tau_c is not None):
                        raise click.UsageError("a linear loop has one sampler: use --tau")
                    if max_rate and method not in ("lifted", "auto"):
                        raise click.UsageError("--max-rate needs --method lifted (the other methods certify a fixed "
                                               "decay rate)")
                    lin = _linear(model)
                    method = resolve_method(method, 1, lin.name)
                    _check_cost(lin, (method,), max_memory, quiet, as_json)
                    _large_loop_note(lin, (method,), quiet, as_json)
                    bar(0, expect=1)
                    cert = certify_linear(lin, method=method, tau=tau, rate="max" if max_rate else "fixed")
                    bar()
                else:
                    if max_rate:
                        raise click.UsageError("--max-rate is for a linear loop given as data (A, B, K) with --method "
                                               "lifted; the two-timer certificate maximises its rate already")
                    loop, problem = _builtin(model, overrides, mode, items, manifold, no_hooks, region_radius, tau,
                                             tau_p, tau_c)
                    method = resolve_method(method, len(loop.samplers), loop.name)
                    settings = _search_settings(method, not no_front, tau_hi, front_grid)
                    cert = _run_model(method, loop, problem, settings, bar)
                text = cert.summary()
                if out is not None:
                    check_out_file(out, force=force)     # it may have appeared meanwhile (not from a locked run)
                    cert.save(out)
                    text += f"\nwrote {out}"
        except (HaiError, ValueError, OSError, ArithmeticError) as exc:
            _fail(exc)
        _emit(cert.to_dict(), as_json, text)
        if not cert.certified:
            sys.exit(exit_status(cert.certified, cert.status.value))

    @main.command("tau-bounds")
    @click.argument("model")
    @_certify_options
    @click.option("--tau-hi", type=float, default=None,
                  help="Upper end of the tau search [s], two samplers (default: CertifySettings.tau_hi, 8 s).")
    @click.option("--front-grid", default=None, metavar="T1,T2,...",
                  help="tau_p values of the trade-off front [s] (default 0.1,0.25,0.5,0.75,1,1.5,2); the "
                       "largest tau_c of each is found by its own bisection on the search bracket.")
    @click.option("--json", "as_json", is_flag=True, help="Print the bounds as JSON.")
    @quiet_option
    def tau_bounds(model, mode, method, manifold, items, no_hooks, region_radius, overrides, max_memory, tau_hi,
                   front_grid, as_json, quiet):
        """Print the admissible tau bounds of MODEL and, for two samplers, the trade-off front."""
        from ..certify import CertifySettings, certify_linear, exact_periodic_limit
        from ..certify import certify as run

        try:
            with progress_bar("tau-bounds", quiet, as_json) as bar:
                if _is_file_model(model):
                    lin = _linear(model)
                    method = resolve_method(method, 1, lin.name)
                    _check_cost(lin, _methods(method), max_memory, quiet, as_json)
                    _large_loop_note(lin, _methods(method), quiet, as_json)
                    bar(0, expect=len(_methods(method)))
                    certs = {}
                    for m in _methods(method):
                        certs[m] = certify_linear(lin, method=m)
                        bar()
                    exact = exact_periodic_limit(lin)
                    name = lin.name
                else:
                    loop, problem = _builtin(model, overrides, mode, items, manifold, no_hooks, region_radius, None,
                                             None, None)
                    method = resolve_method(method, len(loop.samplers), loop.name)
                    if len(loop.samplers) == 1:
                        bar(0, expect=len(_methods(method)))     # one step each; the runs' own totals not added
                        certs = {m: run(loop, problem, CertifySettings(linear_method=m),
                                        progress=lambda n=1, expect=0: bar(n)) for m in _methods(method)}
                        exact, name = certs["tight"].tau_periodic_exact, loop.name
                    else:
                        cert = _run_model(method, loop, problem, _search_settings(method, True, tau_hi, front_grid),
                                          bar)
                        data = {"status": cert.status.value, "kind": cert.kind, "taus": cert.taus,
                                "front": cert.front, "search": cert.search, "methods_tried": cert.methods_tried,
                                "operating_point": cert.operating_point, "reason": cert.reason}
                        text = (cert.summary() + "\n  front (tau_p, largest tau_c; >= where the search ceiling "
                                f"tau_hi = {cert.search.get('tau_hi', float('nan')):g} s was reached): "
                                + cert.front_text())
                        certs = None
            if certs is not None:
                data = {"model": name, "exact_periodic_limit": exact,
                        **{m: {"status": c.status.value, "tau_star": c.tau_star} for m, c in certs.items()}}
                c = certs[method]
                text = (f"{name}: tau* = {c.tau_star} s ({method}); closed form {certs['closed-form'].tau_star} s; "
                        f"exact periodic limit {exact:.5g} s" if exact else f"{name}: tau* = {c.tau_star} s")
        except (HaiError, ValueError, ArithmeticError) as exc:
            _fail(exc)
        _emit(data, as_json, text)

    @main.command()
    @click.argument("cert", type=click.Path(exists=True, dir_okay=False, path_type=Path))
    @click.argument("model", required=False)
    @click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True,
                  help="Seed of the falsification search (an integer >= 0).")
    @click.option("--json", "as_json", is_flag=True, help="Print the checks as JSON.")
    def verify(cert, model, seed, as_json):
        """Recheck the certificate CERT without the SDP solver.

        MODEL: a linear loop file (needed for certificates of loop files), or the built-in model the
        certificate names (optional: it is rebuilt from the certificate's record)."""
        from ._models import verification
        from ..certify import load_certificate

        try:
            c = load_certificate(cert)
            report = verification(cert, c, model, seed)
        except (HaiError, ValueError, ArithmeticError) as exc:
            _fail(exc)
        data = {"accepted": report.accepted, "checks": [{"name": k.name, "passed": k.passed, "detail": k.detail,
                                                          "witness": k.witness} for k in report.checks]}
        text = report.message()
        if not c.certified:
            text += f" (the file records a negative outcome, '{c.status.value}': it proves nothing about stability)"
        data["certificate_status"] = c.status.value
        _emit(data, as_json, text)
        if not report.accepted:
            sys.exit(EXIT_NEGATIVE)
