"""The applied commands and the actuator limits of a run (docs/actuators.md), as the plots
and the headline figures read them.

A plant with the actuator_limits extension outputs what acts on the body beside what the
controller commands: ``thrust_applied`` for ``thrust``, ``torque_applied_body[i]`` for
``torque_body[i]``, ``torque_applied`` for ``torque``, ``force_applied_body[i]`` for
``force_body[i]`` (:func:`applied_name`).  Its limits are parameters: a box
``<command>_min``, ``<command>_max`` (thrust, a unicycle's force) or a symmetric bound
``<base>_max[i]`` / ``<base>_max`` (torques, a rigid body's forces), on only while the
Boolean ``limits`` is true (:func:`actuator_limits`).  Everything here reads values: no
equation of a block is repeated (the saturation itself is the plant's,
fltrack/actuators.py)."""


def applied_name(command):
    """The plant output that carries a command's applied value: thrust -> thrust_applied,
    torque_body[2] -> torque_applied_body[2], torque -> torque_applied."""
    base, bracket, index = command.partition("[")
    if base.endswith("_body"):
        name = base[: -len("_body")] + "_applied_body"
    else:
        name = base + "_applied"
    return name + bracket + index


def applied_columns(results, command_columns):
    """[the recorded column of each command column's applied value, or None]: the first
    other component recording ``<applied_name(variable)>`` (the plant)."""
    comps = sorted({c.split(".", 1)[0] for c in results.columns if "." in c})
    out = []
    for col in command_columns:
        comp, _, var = col.partition(".")
        name = applied_name(var)
        out.append(next((f"{c}.{name}" for c in comps if c != comp and f"{c}.{name}" in results),
                        None))
    return out


def _bool(value):
    if isinstance(value, str):
        return value.strip().lower() in ("true", "1")
    return bool(value)


def _bounds(input_name, value):
    """(lo, hi) of a plant input from its parameters (value(name) -> the value, or None
    where the plant has no such parameter), or None if the plant declares no limit of it."""
    base, bracket, index = input_name.partition("[")
    lo, hi = value(f"{base}_min"), value(f"{base}_max")
    if lo is not None and hi is not None and not bracket:
        return float(lo), float(hi)
    stem = base[: -len("_body")] if base.endswith("_body") else base
    m = value(f"{stem}_max{bracket}{index}")
    return None if m is None else (-abs(float(m)), abs(float(m)))


def actuator_limits(system, params, infos):
    """{applied output "component.variable": [lo, hi]} of every component whose Boolean
    ``limits`` parameter is true and which has applied outputs, its limits taken from the
    run's parameters (params: {component: {variable: Parameter}}, the SSD's bindings, the
    parameter sets and the overrides applied: fltrack.master.system.read_with_parameters),
    else from the model description's start values (infos: {component: ModelInfo}).  Empty
    where no actuator saturates (the applied outputs then equal the commands)."""
    out = {}
    for comp in system.components:
        info = infos.get(comp.name)
        if info is None or "limits" not in info.variables:
            continue
        given = params.get(comp.name, {})

        def value(name, info=info, given=given):
            if name in given:
                return given[name].value
            v = info.variables.get(name)
            return None if v is None or v.causality != "parameter" else v.start

        if not _bool(value("limits")):
            continue
        for name, var in info.variables.items():
            if var.causality != "output" or "_applied" not in name:
                continue
            command = name.replace("_applied_body", "_body").replace("_applied", "")
            b = _bounds(command, value)
            if b is not None:
                out[f"{comp.name}.{name}"] = [b[0], b[1]]
    return out


def at_limit(applied, bounds):
    """Per row: True where the applied value sits on its lower or upper limit (the plant's
    saturation returns the limit itself, and the CSV holds every float exactly: equality)."""
    lo, hi = bounds
    return (applied == lo) | (applied == hi)


def beyond_limit(command, bounds):
    """Per row: True where the command lies outside its limits (the actuator clips it; a
    NaN command is not counted)."""
    lo, hi = bounds
    return (command < lo) | (command > hi)
