"""The planar exosystem's parameter checks (dimension = 2, SE(2) x R^2: docs/math.md, "The
planar exosystem"): which parameters must be planar, and the check the core makes at
construction (through contract.Params, so the compiled exosystem makes it too).

Standard library only: bundled into the exosystem's FMUs with its core."""
from ..geometry import all_, any_, not_
from . import references as refs
from .interface import DIMENSIONS, GEN_GROUPS, PLANAR


#: the parameters whose z components (third entries) a planar exosystem needs 0 -- every
#: vector of the virtual structure's state, offset and reference (Rr_axis is the axis
#: of a turn: about e3 only, checked on its own)
PLANAR_VECTORS = ("ref_center", "br0", "br1", "oV0_world", "VV0_world", "chiV0_world",
                  "chiV0_rate_world", "bV0", "bV0_rate", "alphaV0", "alphaV0_rate",
                  *(f"gen0_{g}" for g in GEN_GROUPS))
#: the body-frame rotation vectors a planar exosystem needs along e3 (x, y components 0)
PLANAR_AXIAL = ("OmegaV0_body", "TV0_body", "TV0_rate_body")


def planar_checks(p):
    """The checks of dimension (a contract.Params p): 2 or 3, and in 2D every parameter of
    the motion planar -- z components 0, rotations about e3 -- so that it stays exactly
    planar (docs/math.md, "The planar exosystem").  The first offending parameter is named."""
    dim = p["dimension"]
    p.check("dimension", not_(any_([dim == d for d in DIMENSIONS])), "unknown dimension ", True,
            "; choose " + " or ".join(f"{d} ({v})" for d, v in DIMENSIONS.items()))
    planar = dim == PLANAR
    kind = p["reference"]
    p.check("reference", all_([planar, kind == refs.CIRCLE]),
            "the circle (27) is not planar (its z component is r cos(w t + phi + pi/4)); in 2D "
            "choose figure8, hover, helix with ref_climb_rate = 0 (a circle in the x-y plane) "
            "or external")
    p.check("ref_climb_rate", all_([planar, kind == refs.HELIX, p["ref_climb_rate"] != 0.0]),
            "a planar helix must not climb: set 0 (a circle in the x-y plane), got ", True)
    for name in PLANAR_VECTORS:
        p.check(f"{name}[3]", all_([planar, p.vec(name)[2] != 0.0]),
                "a planar exosystem (dimension = 2) needs z components 0, got ", True)
    for name in PLANAR_AXIAL:
        v = p.vec(name)
        for i in (0, 1):
            p.check(f"{name}[{i + 1}]", all_([planar, v[i] != 0.0]),
                    "a planar exosystem turns about e3 only: x and y components must be 0, got ",
                    True)
    axis = p.vec("Rr_axis")
    for i in (0, 1):
        p.check(f"Rr_axis[{i + 1}]", all_([planar, p["Rr_rate"] != 0.0, axis[i] != 0.0]),
                "a planar reference attitude turns about e3 only: x and y components must be 0, "
                "got ", True)
    for name, what in (("Rr0", "reference attitude"), ("RV0", "initial attitude")):
        R = p.mat(name)
        for i, j in ((1, 3), (2, 3), (3, 1), (3, 2)):
            p.check(f"{name}[{i},{j}]", all_([planar, R[3 * (i - 1) + j - 1] != 0.0]),
                    f"a planar {what} is a rotation about e3: entries (1,3), (2,3), (3,1), (3,2) "
                    "must be 0, got ", True)
        p.check(f"{name}[3,3]", all_([planar, not_(R[8] > 0.0)]),
                f"a planar {what} is a rotation about e3 (entry (3,3) = 1), got ", True)
    IV = p.sym("IV")
    for i, j in ((1, 3), (2, 3)):
        p.check(f"IV[{i},{j}]", all_([planar, IV[3 * (i - 1) + j - 1] != 0.0]),
                "a planar virtual body needs e3 as a principal axis of I_V (a turn about e3 "
                "stays about e3): entries (1,3) and (2,3) must be 0, got ", True)
