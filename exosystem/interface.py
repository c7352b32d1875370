"""Interface contract of the exosystem (the virtual structure V, paper eqs. 6-16, 26)."""
from ..contract import SUBSTEP_NUMERICS as NUMERICS
from ..contract import (Extension, Interface, Var, matrix3, read_when, symmetric3, tagged,
                        vector)
from ..geometry import IDENTITY
from .references import EXTERNAL, KINDS

N_PORTS = 6
#: the values of the dimension parameter
PLANAR, SPATIAL = 2, 3
DIMENSIONS = {SPATIAL: "spatial (SE(3) x R^3)", PLANAR: "planar (SE(2) x R^2)"}
GEN_GROUPS = ("c", "v", "a", "x1", "y1", "x2", "y2")
GEN_DESC = {"c": "polynomial part (position)", "v": "polynomial part (velocity)",
            "a": "polynomial part (acceleration)", "x1": "oscillator at w, cosine part",
            "y1": "oscillator at w, sine part", "x2": "oscillator at 2 w, cosine part",
            "y2": "oscillator at 2 w, sine part"}

_REF_INPUTS = [f"ref_{q}_in[{i}]" for q in ("pos", "vel", "acc") for i in (1, 2, 3)]


PORT_SIZE = 1 + 3 * len(GEN_GROUPS)  # time stamp and the generator state


# ------------------------------------------------------------------ the contract tiers
#: the exosystem's core is what case (iii) reads and sets: the filter (26) and the gains of
#: (13)/(16), the circle (27), the initial state of o_V and the target and its derivatives
#: 1-4 (15 outputs).  Everything else is an optional extension (docs/interfaces.md).
REFERENCE_KINDS = Extension(
    "reference_kinds",
    "the other built-in references (hover, figure-eight, helix; external): inert while "
    "reference is 1, the paper's circle (27), its start value (ref_climb_rate is then not "
    "read); no outputs",
    switch="reference")
EXTERNAL_REFERENCE = Extension(
    "external_reference",
    "the reference o_r and its derivatives given as inputs ref_*_in (read only with the "
    "external reference kind): inert at their start values 0, i.e. unconnected; no outputs")
TURNING_FRAME = Extension(
    "turning_frame",
    "the reference attitude R_r(t) = Rr0 exp(Rr_rate t Rr_axis^): inert at its start values "
    "(R_r = I, no turn), when the virtual structure does not turn; no outputs")
OFFSET = Extension(
    "offset",
    "the target point's offset b_V in the virtual body (the transition br0 -> br1 and the "
    "offset's initial state): inert at its start values 0, when the target is o_V itself "
    "(the particle case (11)-(12), (16)); no outputs")
ATTITUDE = Extension(
    "attitude",
    "the virtual structure's attitude law replacing (14) (gains kR, kW, inertia IV, the "
    "initial attitude state): inert at its start values (R_V(0) = I at rest, the law then "
    "holds R_V = R_r = I) and without effect on the target while the offset is zero; no "
    "outputs")
FORMATION = Extension(
    "formation",
    "a formation follower's distributed observer: the consensus gain and neighbour weights, "
    "the neighbour ports nbr*_ (inputs), a follower's initial estimate gen0_* (here, not "
    "with the reference kinds: only a follower's outputs depend on it), and its own "
    "generator state coord_* (outputs, for the neighbours): inert while leader is true, its "
    "start value (the reference is the built-in one; coord_* then hold the own reference "
    "generator's state; a leader refuses nonzero nbr*_weight)",
    switch="leader")
PLANAR_EXTENSION = Extension(
    "planar",
    "the planar virtual structure on SE(2) x R^2: inert while dimension is 3, its start "
    "value (spatial, the paper's SE(3) x R^3); no outputs",
    switch="dimension")
DIAGNOSTICS = Extension(
    "diagnostics",
    "the reference o_r(t) and the virtual structure (o_V, R_V, b_V) as outputs: no "
    "parameters or inputs, so always inert; no block reads them (an FMU may lack them: a "
    "metric of o_r is then computed from what the system gives, or skipped with a note)")
EXTENSIONS = (REFERENCE_KINDS, EXTERNAL_REFERENCE, TURNING_FRAME, OFFSET, ATTITUDE, FORMATION,
              PLANAR_EXTENSION, NUMERICS, DIAGNOSTICS)


def _ports():
    out = []
    for k in range(1, N_PORTS + 1):
        port = [Var(f"nbr{k}_t", "input", "s", f"time at which neighbour {k}'s generator state "
                    "holds (it is propagated from there)", start=0.0)]
        for g in GEN_GROUPS:
            port += vector(f"nbr{k}_{g}", "input", "m" if g != "v" and g != "a" else
                           ("m/s" if g == "v" else "m/s2"),
                           f"neighbour {k}'s reference generator state, {GEN_DESC[g]}",
                           frame="world")
        out += read_when(port, f"nbr{k}_weight")   # a port of weight 0 is not read
    return out


def _gen(prefix, causality, desc):
    out = []
    for g in GEN_GROUPS:
        unit = "m/s" if g == "v" else ("m/s2" if g == "a" else "m")
        out += vector(f"{prefix}_{g}", causality, unit, f"{desc}, {GEN_DESC[g]}",
                      start=(0.0, 0.0, 0.0) if causality == "parameter" else None,
                      frame="world", feedthrough=_REF_INPUTS if causality == "output" else ())
    return out


INTERFACE = Interface(
    model_name="fltrack_exosystem",
    description=("Virtual structure (exosystem) of Maithripala & Berg on SE(3) x R^3, eqs. (6)-(10) "
                 "with (13)-(15) through the smoothing filter (26) and an almost-global attitude "
                 "tracking law for (14); outputs the target point o_V + R_V b_V and its derivatives "
                 "1-4.  With a zero offset it is the particle case (11)-(12), (16).  A formation "
                 "follower estimates the leader's reference by consensus with its neighbours.  "
                 "With dimension = 2 it is planar, on SE(2) x R^2."),
    variables=[
        # --- gains
        Var("k1", "parameter", "1/s", "smoothing filter (26) gain k1 on the rate error", start=10.0),
        Var("k2", "parameter", "1/s2", "smoothing filter (26) gain k2 on the error", start=10.0),
        Var("kv", "parameter", "1/s", "velocity gain kv of (13)/(16) and (15)", start=0.5),
        Var("kp", "parameter", "1/s2", "position gain kp of (13)/(16) and (15)", start=0.5),
        *tagged([
            Var("kR", "parameter", "1/s2",
                "attitude gain of the tracking law replacing (14) (1 in the paper's (14))",
                start=1.0),
            Var("kW", "parameter", "1/s",
                "angular-rate gain of the tracking law replacing (14) (kv in the paper's (14))",
                start=0.5),
            *symmetric3("IV", "parameter", "kg.m2", "inertia I_V of the virtual body in (9)",
                        start=(1.0, 1.0, 1.0, 0.0, 0.0, 0.0))], ATTITUDE),
        # --- position reference o_r(t)
        tagged(Var("reference", "parameter", "",
                   "reference o_r(t): " + ", ".join(f"{k} = {v}" for k, v in KINDS.items())
                   + " (external: from the ref_*_in inputs)", start=1, type="Integer",
                   items=KINDS), REFERENCE_KINDS),
        vector("ref_center", "parameter", "m", "centre c of the built-in reference",
               frame="world"),
        Var("ref_radius", "parameter", "m", "radius r of the built-in reference (27)", start=50.0),
        Var("ref_rate", "parameter", "rad/s",
            "angular rate w of the built-in reference (a follower's generator runs at it too)",
            start=1.0),
        Var("ref_phase", "parameter", "rad", "phase phi of the built-in reference", start=0.0),
        tagged(Var("ref_climb_rate", "parameter", "m/s", "vertical speed of the helix reference",
                   start=1.0), REFERENCE_KINDS),
        # --- attitude reference R_r(t) and offset reference b_r(t)
        *tagged([
            *matrix3("Rr0", "parameter", "1",
                     "reference attitude R_r(0) of the virtual structure", start=IDENTITY),
            Var("Rr_rate", "parameter", "rad/s", "constant turn rate of R_r(t) about Rr_axis",
                start=0.0),
            *vector("Rr_axis", "parameter", "1", "axis of the turn of R_r(t)",
                    start=(0.0, 0.0, 1.0), frame="reference body")], TURNING_FRAME),
        *tagged([
            *vector("br0", "parameter", "m", "offset b_r before the transition",
                    frame="virtual body"),
            *vector("br1", "parameter", "m", "offset b_r after the transition",
                    frame="virtual body"),
            Var("br_t0", "parameter", "s", "start of the b_r transition", start=0.0),
            Var("br_duration", "parameter", "s",
                "duration of the b_r transition (degree-9 smoothstep, C4); must be > 0 if "
                "br1 != br0", start=0.0)], OFFSET),
        # --- formation
        *tagged([
            Var("leader", "parameter", "",
                "true: track the reference itself; false: estimate the leader's reference "
                "generator by consensus with the neighbour inputs (distributed observer)",
                start=True, type="Boolean"),
            Var("kappa", "parameter", "1/s", "consensus gain of the distributed observer",
                start=1.0),
            *[Var(f"nbr{k}_weight", "parameter", "1",
                  f"weight of neighbour port {k} in the consensus (0: unused)", start=0.0)
              for k in range(1, N_PORTS + 1)]], FORMATION),
        # --- initial state of the virtual structure
        vector("oV0_world", "parameter", "m", "initial position o_V(0)", frame="world"),
        vector("VV0_world", "parameter", "m/s", "initial velocity do_V/dt (0) = R_V V_V",
               frame="world"),
        vector("chiV0_world", "parameter", "m/s2",
               "initial acceleration R_V chi_V (0) of o_V", frame="world"),
        vector("chiV0_rate_world", "parameter", "m/s3", "initial rate of R_V chi_V", frame="world"),
        *tagged([
            *matrix3("RV0", "parameter", "1", "initial attitude R_V(0) (virtual body to world)",
                     start=IDENTITY),
            *vector("OmegaV0_body", "parameter", "rad/s", "initial angular velocity Omega_V(0)",
                    frame="virtual body"),
            *vector("TV0_body", "parameter", "rad/s2", "initial control T_V(0)",
                    frame="virtual body"),
            *vector("TV0_rate_body", "parameter", "rad/s3", "initial rate of T_V",
                    frame="virtual body")], ATTITUDE),
        *tagged([
            *vector("bV0", "parameter", "m", "initial offset b_V(0)", frame="virtual body"),
            *vector("bV0_rate", "parameter", "m/s", "initial offset rate", frame="virtual body"),
            *vector("alphaV0", "parameter", "m/s2", "initial offset control alpha_V(0)",
                    frame="virtual body"),
            *vector("alphaV0_rate", "parameter", "m/s3", "initial rate of alpha_V",
                    frame="virtual body")], OFFSET),
        *tagged(_gen("gen0", "parameter",
                     "a follower's initial estimate of the reference generator"), FORMATION),
        tagged(Var("max_substep", "parameter", "s",
                   "largest internal step of the numerical integrator (used unless the step is "
                   "exact)", start=0.01), NUMERICS),
        tagged(Var("dimension", "parameter", "",
                   "3: the virtual structure on SE(3) x R^3; 2: planar, on SE(2) x R^2 (the x-y "
                   "plane: every z component 0, every rotation about e3; the vectors stay "
                   "3-vectors, z = 0, and an external reference's z inputs are not read)",
                   start=3, type="Integer", items=DIMENSIONS), PLANAR_EXTENSION),
        # --- inputs
        *read_when(tagged([
            *vector("ref_pos_in", "input", "m", "external reference position o_r",
                    frame="world"),
            *vector("ref_vel_in", "input", "m/s", "external reference velocity do_r/dt",
                    frame="world"),
            *vector("ref_acc_in", "input", "m/s2", "external reference acceleration d2o_r/dt2",
                    frame="world")], EXTERNAL_REFERENCE), "reference", EXTERNAL),
        *tagged(_ports(), FORMATION),
        # --- outputs
        vector("target_pos", "output", "m", "target point o_V + R_V b_V for the vehicle",
               start=None, frame="world"),
        vector("target_vel", "output", "m/s", "target velocity gamma_V", start=None,
               frame="world"),
        vector("target_acc", "output", "m/s2", "target acceleration gamma_V'", start=None,
               frame="world"),
        vector("target_jerk", "output", "m/s3", "target jerk gamma_V''", start=None,
               frame="world"),
        vector("target_snap", "output", "m/s4", "target snap gamma_V'''", start=None,
               frame="world", feedthrough=_REF_INPUTS),
        *tagged(vector("ref_pos", "output", "m",
                       "reference position o_r(t) (a follower: its estimate)", start=None,
                       frame="world", feedthrough=_REF_INPUTS[0:3]), DIAGNOSTICS),
        *tagged([
            Var("coord_t", "output", "s", "time at which the coord_* outputs hold"),
            *_gen("coord", "output", "reference generator state, for the neighbours' "
                  "consensus")], FORMATION),
        *tagged([
            *vector("vs_pos", "output", "m", "virtual structure origin o_V", start=None,
                    frame="world"),
            *matrix3("vs_R", "output", "1",
                     "virtual structure attitude R_V (virtual body to world)"),
            *vector("vs_offset", "output", "m", "offset b_V of the target point", start=None,
                    frame="virtual body")], DIAGNOSTICS),
    ],
    default_experiment={"startTime": 0.0, "stopTime": 40.0, "stepSize": 0.01},
    extensions=EXTENSIONS,
    version=1,
    # the core's 63 continuous states, in state-vector order (named after the parameters that give
    # their initial values; static parts have zero derivatives)
    states=(
        ("oV_world", 3, "m", "virtual structure origin o_V [world frame]"),
        ("VV_world", 3, "m/s", "velocity do_V/dt [world frame]"),
        ("chiV_world", 3, "m/s2", "acceleration a_V = R_V chi_V [world frame]"),
        ("chiV_rate_world", 3, "m/s3", "rate of a_V [world frame]"),
        ("gen_c", 3, "m", "reference generator, polynomial part (position)"),
        ("gen_v", 3, "m/s", "reference generator, polynomial part (velocity)"),
        ("gen_a", 3, "m/s2", "reference generator, polynomial part (acceleration)"),
        ("gen_x1", 3, "m", "reference generator, oscillator at w, cosine part"),
        ("gen_y1", 3, "m", "reference generator, oscillator at w, sine part"),
        ("gen_x2", 3, "m", "reference generator, oscillator at 2 w, cosine part"),
        ("gen_y2", 3, "m", "reference generator, oscillator at 2 w, sine part"),
        ("RV", 9, "1", "attitude R_V, virtual body to world (integrated as 9 states)"),
        ("OmegaV_body", 3, "rad/s", "angular velocity Omega_V [virtual body frame]"),
        ("TV_body", 3, "rad/s2", "filtered control T_V [virtual body frame]"),
        ("TV_rate_body", 3, "rad/s3", "rate of T_V [virtual body frame]"),
        ("bV", 3, "m", "offset b_V of the target point [virtual body frame]"),
        ("bV_rate", 3, "m/s", "offset rate [virtual body frame]"),
        ("alphaV", 3, "m/s2", "filtered offset control alpha_V [virtual body frame]"),
        ("alphaV_rate", 3, "m/s3", "rate of alpha_V [virtual body frame]"),
    ),
)
