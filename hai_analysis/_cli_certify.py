"""Command line, certificate part: ``certify``, ``tau-bounds``, ``verify``.

MODEL is the name of a built-in model (``search_and_rescue``) or the path of
a data file (JSON or TOML) describing a linear sampled-data loop with keys
``A``, ``B``, ``K`` (and optionally ``C``, ``name``): data only, nothing is
imported or evaluated.  Exit codes: 0 certified / accepted, 1 not certified
/ rejected, 2 bad input.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import click

from ._cli_common import EXIT_NEGATIVE
from ._cli_common import emit as _emit
from ._cli_common import fail as _fail
from ._errors import HaiError




def _is_file_model(model: str) -> bool:
    return Path(model).suffix.lower() in (".json", ".toml")


def _linear(model: str):
    from .certify import LinearLoop

    if not Path(model).is_file():
        raise click.UsageError(f"model file {model!r} does not exist")
    return LinearLoop.from_file(model)


def _sr_config(overrides):
    from .library import parse_overrides, resolve_model

    _spec, config, loop, params = resolve_model("search_and_rescue", parse_overrides(overrides))
    return config, params


def _tau_pair(tau, tau_p, tau_c):
    if tau is not None and (tau_p is not None or tau_c is not None):
        raise click.UsageError("give either --tau or --tau-p/--tau-c, not both")
    if (tau_p is None) != (tau_c is None):
        raise click.UsageError("give both --tau-p and --tau-c")
    if tau is not None:
        return tau, tau
    return tau_p, tau_c



def register(main: click.Group) -> None:
    """Add the certificate commands to the CLI group ``main``."""

    @main.command()
    @click.argument("model")
    @click.option("--mode", type=click.Choice(["design", "check"]), default="design", show_default=True,
                  help="design: search V_i and derive the trigger; check: use the model's own trigger functions.")
    @click.option("--manifold", "manifold_kind", type=click.Choice(["forced", "reference"]), default="forced",
                  show_default=True, help="X* the certificate is relative to (built-in example).")
    @click.option("--method", type=click.Choice(["closed-form", "tight"]), default="tight", show_default=True,
                  help="Method for a linear loop file.")
    @click.option("--tau", type=float, default=None, help="Certify tau_p = tau_c = TAU [s].")
    @click.option("--tau-p", type=float, default=None, help="Requested tau_p [s].")
    @click.option("--tau-c", type=float, default=None, help="Requested tau_c [s].")
    @click.option("--set", "overrides", multiple=True, metavar="NAME=VALUE", help="Parameter or setting override.")
    @click.option("--out", type=click.Path(dir_okay=False, path_type=Path), default=None,
                  help="Write the certificate (JSON) here.")
    @click.option("--json", "as_json", is_flag=True, help="Print the certificate as JSON.")
    def certify(model, mode, manifold_kind, method, tau, tau_p, tau_c, overrides, out, as_json):
        """Certify MODEL: tau bounds with a checkable certificate, or 'not certified' and why."""
        try:
            tp, tc = _tau_pair(tau, tau_p, tau_c)
            for v in (tp, tc):
                if v is not None and not v > 0:
                    raise click.UsageError(f"tau values must be positive; got {v}")
            if _is_file_model(model):
                from .certify import certify_linear

                if tp is not None and tp != tc:
                    raise click.UsageError("a linear loop has one sampler: use --tau")
                cert = certify_linear(_linear(model), method=method, tau=tp)
                text = f"{cert.status.value}: tau* = {cert.tau_star} s ({cert.method}); {cert.reason}"
            elif model == "search_and_rescue":
                from .library import certify_search_and_rescue

                config, params = _sr_config(overrides)
                cert = certify_search_and_rescue(config, manifold_kind=manifold_kind, mode=mode, tau_p=tp, tau_c=tc,
                                                 params=params)
                text = cert.summary()
            else:
                raise click.UsageError(f"unknown model {model!r}: give 'search_and_rescue' or a .json/.toml loop file")
            if out is not None:
                cert.save(out)
                text += f"\nwrote {out}"
        except (HaiError, ValueError, OSError) as exc:
            _fail(exc)
        _emit(cert.to_dict(), as_json, text)
        if not cert.certified:
            sys.exit(EXIT_NEGATIVE)

    @main.command("tau-bounds")
    @click.argument("model")
    @click.option("--method", type=click.Choice(["closed-form", "tight"]), default="tight", show_default=True,
                  help="Bound for a linear loop file (both are printed with --json).")
    @click.option("--set", "overrides", multiple=True, metavar="NAME=VALUE", help="Parameter or setting override.")
    @click.option("--json", "as_json", is_flag=True, help="Print the bounds as JSON.")
    def tau_bounds(model, method, overrides, as_json):
        """Print the admissible tau bounds of MODEL and, for two samplers, the trade-off front."""
        try:
            if _is_file_model(model):
                from .certify import certify_linear, exact_periodic_limit

                loop = _linear(model)
                certs = {m: certify_linear(loop, method=m) for m in ("closed-form", "tight")}
                exact = exact_periodic_limit(loop)
                data = {"model": loop.name, "exact_periodic_limit": exact,
                        **{m: {"status": c.status.value, "tau_star": c.tau_star} for m, c in certs.items()}}
                c = certs[method]
                text = (f"{loop.name}: tau* = {c.tau_star} s ({method}); closed form "
                        f"{certs['closed-form'].tau_star} s; exact periodic limit {exact:.5g} s")
            elif model == "search_and_rescue":
                from .library import certify_search_and_rescue

                config, params = _sr_config(overrides)
                cert = certify_search_and_rescue(config, params=params, front=True)
                data = {"status": cert.status.value, "tau_p_star": cert.tau_p_star, "tau_c_star": cert.tau_c_star,
                        "front": cert.front, "manifold": cert.manifold}
                text = cert.summary() + "\n  front (tau_p, largest tau_c): " + ", ".join(
                    f"({a:g}, {b:g})" for a, b in cert.front)
            else:
                raise click.UsageError(f"unknown model {model!r}: give 'search_and_rescue' or a .json/.toml loop file")
        except (HaiError, ValueError) as exc:
            _fail(exc)
        _emit(data, as_json, text)

    @main.command()
    @click.argument("cert", type=click.Path(exists=True, dir_okay=False, path_type=Path))
    @click.argument("model")
    @click.option("--json", "as_json", is_flag=True, help="Print the checks as JSON.")
    def verify(cert, model, as_json):
        """Recheck the certificate CERT against MODEL without the SDP solver."""
        from .certify import Certificate, SmallGainCertificate
        from .certify import verify as verify_linear

        try:
            try:
                raw = json.loads(cert.read_text(encoding="utf-8"))
            except (json.JSONDecodeError, UnicodeDecodeError) as exc:
                raise click.UsageError(f"{cert} is not a JSON certificate ({exc})") from None
            if not isinstance(raw, dict):
                raise click.UsageError(f"{cert} is not a certificate (a JSON object is expected)")
            kind = raw.get("kind")
            if _is_file_model(model):
                report = verify_linear(Certificate.load(cert), _linear(model))
            elif model == "search_and_rescue":
                if kind != "two-block-small-gain":
                    raise click.UsageError(f"{cert} is not a certificate of the built-in example")
                from .library import verify_search_and_rescue

                report = verify_search_and_rescue(SmallGainCertificate.load(cert))
            else:
                raise click.UsageError(f"unknown model {model!r}: give 'search_and_rescue' or a .json/.toml loop file")
        except (HaiError, ValueError) as exc:
            _fail(exc)
        data = {"accepted": report.accepted, "checks": [{"name": c.name, "passed": c.passed, "detail": c.detail,
                                                          "witness": c.witness} for c in report.checks]}
        text = report.message()
        status = raw.get("status")
        if kind == "two-block-small-gain" and status != "certified":
            text += f" (the file records a negative outcome, '{status}': it proves nothing about stability)"
        data["certificate_status"] = status
        _emit(data, as_json, text)
        if not report.accepted:
            sys.exit(EXIT_NEGATIVE)
