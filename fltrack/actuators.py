"""Actuator limits and anti-windup: the parameters, the saturation and the conditional
integration rule shared by every vehicle's plant and controller (docs/actuators.md).

Bundled into the FMUs (standard library only) and traced by fltrack.build.compiled: every
value branch goes through geometry.select, the checks through contract.Params.

The pattern (the quadrotor's names; a vehicle with other command names passes its own):

* **plant** (the actual actuators): ``limits`` (Boolean, default false: the commands act
  unchanged and every result stays bit-identical), ``thrust_min``, ``thrust_max`` [N] (the
  force command's box), ``torque_max[i]`` [N m] (|tau_i| <= torque_max[i], body frame);
  the applied values are outputs ``thrust_applied``, ``torque_applied_body[i]`` (direct
  feedthrough of the commands): :func:`plant_limit_variables`, :func:`check_limits`,
  :func:`read_limits`, :func:`applied`.
* **controller** (its own, nominal knowledge of the limits): ``anti_windup`` (Integer:
  0 off, 1 conditional integration) and the same ``thrust_min``, ``thrust_max``,
  ``torque_max[i]``: :func:`controller_limit_variables`, :func:`check_anti_windup`,
  :func:`read_limits`, and the rule's pieces :func:`saturate`, :func:`clamped_chain`,
  :func:`pushes_out`.
"""
from .contract import Extension, Var, tagged, vector
from . import geometry
from .geometry import all_, any_, not_, select

#: anti_windup values: 0 off, 1 conditional integration (docs/actuators.md derives it)
ANTI_WINDUP = {0: "off", 1: "conditional integration"}

#: the plant's optional extension (contract tier): inert while ``limits`` is false, when the
#: applied outputs equal the commands
ACTUATOR_LIMITS = Extension(
    "actuator_limits",
    "saturating actuators: the commands clipped to a box while `limits` is true, and the "
    "applied commands as outputs; inert while `limits` is false, its start value (the "
    "commands act unchanged, the applied outputs equal the commands)",
    switch="limits")
#: the controller's optional extension: inert while ``anti_windup`` is 0 (off)
ANTI_WINDUP_EXTENSION = Extension(
    "anti_windup",
    "conditional-integration anti-windup against the controller's nominal actuator limits "
    "while `anti_windup` is not 0; inert while it is 0 (off), its start value (the limits "
    "are then not read); no outputs",
    switch="anti_windup")


_tagged = tagged


def _torque_vars(torque, size, start, causality, unit, description, frame, feedthrough=()):
    """A scalar Var (size None) or the vector name[1..size]."""
    if size is None:
        return [Var(torque, causality, unit, description, start=start, frame=frame,
                    feedthrough=feedthrough)]
    return vector(torque, causality, unit, description, start=start, frame=frame,
                  size=size, feedthrough=feedthrough)


def limit_parameters(force="thrust", force_unit="N", force_min=0.0, force_max=2.0,
                     torque="torque_max", torque_size=3, torque_start=1.0,
                     torque_unit="N.m", frame="body", whose="actual"):
    """The limit parameters: force_min, force_max (<force>_min, <force>_max) and the torque
    magnitude limits (a vector of torque_size, or one scalar if torque_size is None;
    torque_start: one number for every component, or one per component)."""
    if torque_size is None:
        start = float(torque_start)
    else:
        start = ((float(torque_start),) * torque_size if isinstance(torque_start, (int, float))
                 else tuple(torque_start))
    return [
        Var(f"{force}_min", "parameter", force_unit,
            f"{whose} lower limit of the {force} command (the actuator's box "
            f"[{force}_min, {force}_max])", start=force_min),
        Var(f"{force}_max", "parameter", force_unit,
            f"{whose} upper limit of the {force} command; must be > {force}_min",
            start=force_max),
        *_torque_vars(torque, torque_size, start, "parameter", torque_unit,
                      f"{whose} limit of |torque command| (each component, symmetric); "
                      "must be > 0", frame),
    ]


def plant_limit_variables(force="thrust", torque="torque_body", torque_size=3,
                          applied_torque="torque_applied_body", **kw):
    """The plant's Boolean ``limits``, its limit parameters and the applied-command outputs
    (``<force>_applied``, ``applied_torque``), with their feedthrough from the commands."""
    tnames = ([torque] if torque_size is None
              else [f"{torque}[{i + 1}]" for i in range(torque_size)])
    out = [Var("limits", "parameter", "",
               "if true, the actuators saturate: the applied force is the command clipped to "
               f"[{force}_min, {force}_max], each applied torque component clipped to "
               "+-torque_max (false: the commands act unchanged)", start=False,
               type="Boolean"),
           *limit_parameters(force=force, torque_size=torque_size, **kw)]
    outs = [Var(f"{force}_applied", "output", kw.get("force_unit", "N"),
                f"applied {force}: the command {force}, saturated if limits",
                feedthrough=[force])]
    unit = kw.get("torque_unit", "N.m")
    frame = kw.get("frame", "body")
    if torque_size is None:
        outs.append(Var(applied_torque, "output", unit, "applied torque (saturated if limits)",
                        frame=frame, feedthrough=tnames))
    else:
        for i, n in enumerate(tnames):
            outs.append(Var(f"{applied_torque}[{i + 1}]", "output", unit,
                            f"applied torque (saturated if limits), component {i + 1}",
                            frame=frame, feedthrough=[n], group=applied_torque))
    return _tagged(out, ACTUATOR_LIMITS), _tagged(outs, ACTUATOR_LIMITS)


def controller_limit_variables(force="thrust", torque_size=3, **kw):
    """The controller's ``anti_windup`` Integer and its (nominal) limit parameters."""
    return _tagged([Var("anti_windup", "parameter", "",
                        "anti-windup: " + ", ".join(f"{k} = {v}" for k, v in ANTI_WINDUP.items())
                        + f" (uses the nominal limits {force}_min, {force}_max, torque_max)",
                        start=0, type="Integer", items=ANTI_WINDUP),
                    *limit_parameters(force=force, torque_size=torque_size, whose="nominal",
                                      **kw)], ANTI_WINDUP_EXTENSION)


def torque_names(torque="torque_max", torque_size=3):
    return [torque] if torque_size is None else [f"{torque}[{i + 1}]" for i in range(torque_size)]


def check_limits(p, force="thrust", torque="torque_max", torque_size=3, force_unit="N"):
    """The limit parameters' checks, through contract.Params (recorded for the compiled FMU):
    <force>_max > <force>_min, every torque limit > 0.  Made whether or not the limits are
    on (the defaults pass), so nonsense is refused before it could be switched on."""
    lo, hi = f"{force}_min", f"{force}_max"
    p.check(hi, not_(p[hi] > p[lo]), f"must be > {lo} (the actuator's box [{lo}, {hi}] "
            "is empty), got ", True)
    for n in torque_names(torque, torque_size):
        p.check(n, not_(p[n] > 0.0), "torque limit must be > 0 N.m, got ", True)


def read_limits(p, force="thrust", torque="torque_max", torque_size=3):
    """(force_min, force_max, (torque limits...)) from the (checked) parameters; traced."""
    return (p[f"{force}_min"], p[f"{force}_max"],
            tuple(p[n] for n in torque_names(torque, torque_size)))


def check_anti_windup(p):
    """anti_windup is one of ANTI_WINDUP's keys (else a ParameterError naming it)."""
    mode = p["anti_windup"]
    p.check("anti_windup", not_(any_([mode == k for k in ANTI_WINDUP])),
            "unknown anti-windup mode ", True,
            "; choose " + ", ".join(f"{k} ({v})" for k, v in ANTI_WINDUP.items()))


# ---------------------------------------------------------------------- the traced rules
#: the largest double: a box [-BIG, BIG] clips no finite value
BIG = 1.7976931348623157e308


def saturate(v, lo, hi):
    """v clipped to [lo, hi] (lo < hi) as min(max(v, lo), hi), through OPS.max (traced: C's
    fmax), which keeps the sign of a zero v in C as in Python (a traced select would not:
    CasADi's if_else adds the two branches, -0.0 + 0 = +0.0).  v must be finite (the
    commands are inputs, refused when not finite; fmax and Python's max differ on nan)."""
    mx = geometry.OPS.max   # looked up at each call: the generator swaps geometry.OPS
    return -mx(-mx(v, lo), -hi)


def applied(on, force, torques, lim):
    """(applied force, applied torques) for the commands: clipped to the box if on, else to
    [-BIG, BIG], i.e. the commands themselves, bit for bit (the box, not the result, is
    chosen by select)."""
    lo, hi, tmax = lim
    f = saturate(force, select(on, lo, -BIG), select(on, hi, BIG))
    t = tuple(saturate(c, select(on, -m, -BIG), select(on, m, BIG)) for c, m in zip(torques, tmax))
    return f, t


def clamped_chain(f, fd, fdd, lo, hi, rate):
    """(df/dt, dfd/dt) of the controller's force extension f' = fd, fd' = fdd with f held in
    [lo, hi] (conditional integration of the chain): at a limit, while fd points out of the
    box, f stops (df/dt = 0), the law's outward part of fdd is dropped and fd decays at
    ``rate`` (the extension's fastest pole rate), so neither f nor fd winds up; inside the
    box, or moving back into it, the chain is the law's."""
    up = all_([f >= hi, fd > 0.0])
    down = all_([f <= lo, fd < 0.0])
    held = any_([up, down])
    inward = select(up, select(fdd < 0.0, fdd, 0.0), select(fdd > 0.0, fdd, 0.0))
    return select(held, 0.0, fd), select(held, inward - rate * fd, fdd)


def pushes_out(command, delta, lo, hi):
    """True if command is at (or beyond) a limit of [lo, hi] and delta, the change the
    integrator makes to it, points further out."""
    return any_([all_([command >= hi, delta > 0.0]), all_([command <= lo, delta < 0.0])])


def project_chain(f, fd, lo, hi):
    """(f, fd) after a step of the clamped chain: f back in [lo, hi] (a step may pass a
    limit by up to h |fd| before the switch of clamped_chain sees it), and at a limit the
    outward part of fd removed.  The discrete form of the same rule: the controller's
    thrust state never leaves the actuator's box."""
    up = all_([f >= hi, fd > 0.0])
    down = all_([f <= lo, fd < 0.0])
    return saturate(f, lo, hi), select(any_([up, down]), 0.0, fd)
