"""``posedyn fit DEMO -o MODEL``: learn the pose DS (or a DMP) from a demonstration."""

from __future__ import annotations

import math

import click

from posedyn_cli.commands.options import PlannerChoice, accept_option, deferred, ranged
from posedyn_cli.learning.settings import (
    DEFAULT_MAX_ANGULAR_SPEED,
    DEFAULT_MAX_LINEAR_SPEED,
    DMP_VARIANTS,
    FORCE_LAM_RANGE,
    GAMMA1_DIVISORS,
    MAX_DMP_WEIGHTS,
    MAX_MAPS,
    ORIENTATION_MAPS,
    DmpSettings,
    FitSettings,
    PoseDSSettings,
    field_ranges,
)
from posedyn_cli.ranges import Range

__all__ = ["MAX_DMP_WEIGHTS", "MAX_MAPS", "command"]

#: The ranges the settings declare: the options take their bounds from them, and a model
#: file's header is checked against the same objects when it is read back.
_FIT = field_ranges(FitSettings)
_DS = field_ranges(PoseDSSettings)
_DMP = field_ranges(DmpSettings)


def _counts(rng: Range) -> click.IntRange:
    """The click type of an integer option with the declared range ``rng``."""
    return click.IntRange(int(rng.min), int(rng.max), min_open=rng.min_open, max_open=rng.max_open)


def _unused_options(method: str) -> tuple[str, ...]:
    """The method-specific ``fit`` options (parameter names) another method takes."""
    from posedyn_cli import planners

    own = planners.get(method, "--method").fit_options
    others = (planners.get(m).fit_options for m in planners.fitting_names())
    return tuple(sorted({o for opts in others for o in opts} - set(own)))


def _check_method_options(ctx: click.Context) -> None:
    """Refuse an option given on the command line that the chosen method does not use."""
    for name in _unused_options(ctx.params["method"]):
        if ctx.get_parameter_source(name) == click.core.ParameterSource.COMMANDLINE:
            opt = {"n_maps": "maps"}.get(name, name).replace("_", "-")
            raise click.UsageError(
                f"option --{opt} does not apply to --method {ctx.params['method']}", ctx=ctx
            )


def _command_line(ctx: click.Context) -> str:
    """The command line as given (the options the method uses), for the metadata.

    Options left out take the settings' defaults; the model stores the settings in full.
    """
    parts = ["posedyn fit", str(ctx.params["demo"]), "-o", str(ctx.params["output"])]
    unused = _unused_options(ctx.params["method"])
    for name, value in ctx.params.items():
        if name == "start_pin" and value is not None:
            parts += ["--start-pin", "true" if value else "false"]
            continue
        if isinstance(value, bool):  # a flag: named only when given
            if value:
                parts.append(f"--{name.replace('_', '-')}")
            continue
        if name not in ("demo", "output", *unused) and value is not None:
            opt = {"n_maps": "maps"}.get(name, name).replace("_", "-")
            parts += [f"--{opt}", str(value)]
    return " ".join(parts)


@click.command("fit")
@click.argument("demo", type=click.Path(dir_okay=False))
@click.option(
    "-o",
    "--output",
    "output",
    required=True,
    type=click.Path(dir_okay=False),
    help="Model file to write (.npz, kind model-ds or model-dmp).",
)
@click.option(
    "--method",
    type=PlannerChoice(fitting=True),
    default="ds",
    help="Pose DS (diffeomorphic matching) or the DMP baseline.",
)
@click.option(
    "--dmp-variant",
    type=click.Choice(DMP_VARIANTS),
    **deferred(
        "DMP variant: 7 independent DMPs (the paper's) or the quaternion DMP.", DmpSettings.variant
    ),
)
@click.option(
    "--dmp-weights",
    type=_counts(_DMP["n_weights"]),
    **deferred("DMP basis functions per dimension.", DmpSettings.n_weights),
)
@click.option(
    "--maps",
    "n_maps",
    type=_counts(_FIT["n_maps"]),
    **deferred("DS: most iterative maps K of h1 (plus two pinning maps).", FitSettings.n_maps),
)
@click.option(
    "--match-beta",
    type=ranged(_FIT["beta"]),
    **deferred("DS: matching step factor in (0, 1].", FitSettings.beta),
)
@click.option(
    "--rho-fraction",
    type=ranged(_FIT["rho_fraction"]),
    **deferred(
        "DS: fraction of the diffeomorphism bound rho*|v| < e^0.5/sqrt(2).",
        FitSettings.rho_fraction,
    ),
)
@click.option(
    "--tolerance",
    type=ranged(_FIT["tolerance"]),
    **deferred(
        "DS: stop adding maps once every sample matches within this, m.", FitSettings.tolerance
    ),
)
@click.option(
    "--beta",
    type=ranged(_DS["beta"]),
    **deferred("DS: orientation gain beta < 0 of the latent DS, 1/s.", PoseDSSettings.beta),
)
@click.option(
    "--p-ratio",
    type=ranged(_DS["p_ratio"]),
    **deferred(
        "DS: a in P = R diag(-1,-a,-a) R^T (pull onto the demo line a times faster).",
        PoseDSSettings.p_ratio,
    ),
)
@click.option(
    "--force-lam",
    type=ranged(FORCE_LAM_RANGE),
    default=None,
    help="Force smoothing-spline parameter, > 0 (default: by GCV); DS and DMP.",
)
@click.option(
    "--resume-gate",
    type=ranged(_DS["resume_gate"]),
    **deferred(
        "DS: d0 (m) of the resume gate: progress along the demo is scaled "
        "by 1/(1+(d/d0)^4) of the off-path distance d, so a displaced tool "
        "returns first, then resumes; 0 = the paper's DS. Stored in the model.",
        PoseDSSettings.resume_gate,
    ),
)
@click.option(
    "--orientation-maps",
    type=click.Choice(ORIENTATION_MAPS),
    **deferred(
        "DS: g1 a spline over the latent line and g2 its closed form, or both fitted by "
        "the iterative method (the paper's, eq. 10).",
        PoseDSSettings.orientation_maps,
    ),
)
@click.option(
    "--gamma1-divisor",
    type=click.Choice(GAMMA1_DIVISORS),
    **deferred(
        "DS: the sample count n of eq. 12, gamma1 = |x1| / (n dt |x|) (the paper's: N).",
        PoseDSSettings.gamma1_divisor,
    ),
)
@click.option(
    "--start-pin",
    type=click.BOOL,
    metavar="true|false",
    **deferred(
        "DS: pin h1 at the demo's start point with one extra map (false: the end pin only, "
        "the iterative method as printed).",
        PoseDSSettings.start_pin,
    ),
)
@click.option(
    "--pipeline",
    type=click.Path(dir_okay=False),
    default=None,
    help="Pipeline file whose [fit] table sets the DS's form (orientation_maps, "
    "gamma1_divisor, p_ratio, start_pin); an option given here wins over its key.",
)
@click.option(
    "--no-force",
    is_flag=True,
    default=False,
    help="Fit the motion alone, with no demonstrated force (for plan; reproduce "
    "refuses such a model). Without it a demo with no fx..tz is refused.",
)
@click.option(
    "--strokes",
    default=None,
    metavar="auto|T1,T2,...",
    help="DS: one DS per stroke (split at the reversals along the surface and where the "
    "path comes back over itself, or at the times T1,T2,... s), in one model-strokes file.",
)
@accept_option("the model's metadata")
def command(
    demo: str,
    output: str,
    method: str,
    dmp_variant: str | None,
    dmp_weights: int | None,
    n_maps: int | None,
    match_beta: float | None,
    rho_fraction: float | None,
    tolerance: float | None,
    beta: float | None,
    p_ratio: float | None,
    force_lam: float | None,
    resume_gate: float | None,
    orientation_maps: str | None,
    gamma1_divisor: str | None,
    start_pin: bool | None,
    pipeline: str | None,
    no_force: bool,
    accept: str | None,
    strokes: str | None,
) -> None:
    """Fit a model to the demonstration DEMO (trajectory Parquet) and write MODEL."""
    from posedyn_cli.stages.fit import run_fit

    _check_method_options(click.get_current_context())
    res = run_fit(
        demo,
        output,
        method=method,
        dmp_variant=dmp_variant,
        n_maps=n_maps,
        match_beta=match_beta,
        rho_fraction=rho_fraction,
        tolerance=tolerance,
        beta=beta,
        p_ratio=p_ratio,
        dmp_weights=dmp_weights,
        force_lam=force_lam,
        resume_gate=resume_gate,
        orientation_maps=orientation_maps,
        gamma1_divisor=gamma1_divisor,
        start_pin=start_pin,
        pipeline=pipeline,
        no_force=no_force,
        accept=accept,
        strokes=strokes,
        command=_command_line(click.get_current_context()),
        announce=lambda message: click.echo(f"posedyn: {message}", err=True),
    )
    if res.recording is not None:
        click.echo(res.recording)
    if res.warning is not None:
        click.echo(f"posedyn: warning: {res.warning}", err=True)
    what = res.error_kind
    extra = []
    if res.force_time:
        extra.append(f"force smoothing {res.force_time * 1e3:.1f} ms")
    if res.jit_time:
        extra.append(f"JIT compile/cache load {res.jit_time * 1e3:.0f} ms")
    click.echo(
        f"fit {res.method}: {res.n_samples} samples in {res.fit_time * 1e3:.1f} ms"
        + (f" (+ {', '.join(extra)})" if extra else "")
    )
    click.echo(
        f"{what} error: position RMS {res.position_error * 1e3:.3f} mm "
        f"(max {res.position_max * 1e3:.3f} mm), orientation RMS "
        f"{math.degrees(res.orientation_error):.3f} deg "
        f"(max {math.degrees(res.orientation_max):.3f} deg)"
    )
    if "n_strokes" in res.details:
        spans = ", ".join(f"{a:.2f}-{b:.2f}" for a, b in res.details["spans"])
        click.echo(
            f"strokes: {res.details['n_strokes']} ({spans} s), maps: {res.details['n_maps']}"
        )
    elif "n_maps" in res.details:
        click.echo(
            f"maps: {res.details['n_maps']} (start/end residual "
            f"{res.details['start_error'] * 1e3:.2g}/{res.details['end_error'] * 1e3:.2g}"
            " mm)"
        )
        if "g1_maps" in res.details:
            click.echo(
                f"orientation maps (iterative): g1 {res.details['g1_maps']}, g2 "
                f"{res.details['g2_maps']} (RMS {math.degrees(res.details['g1_rms']):.3f} / "
                f"{math.degrees(res.details['g2_rms']):.4f} deg)"
            )
        v = res.details["demo_peak_speed"]
        w = res.details["demo_peak_angular_speed"]
        if v > DEFAULT_MAX_LINEAR_SPEED or w > DEFAULT_MAX_ANGULAR_SPEED:
            click.echo(
                f"note: the demo peaks at {v:.3f} m/s and {w:.3f} rad/s, above the default DS "
                f"caps ({DEFAULT_MAX_LINEAR_SPEED} m/s, {DEFAULT_MAX_ANGULAR_SPEED} rad/s): "
                "a capped rollout lags the demo; raise the caps in plan/reproduce"
            )
    click.echo(f"wrote {res.path}")
