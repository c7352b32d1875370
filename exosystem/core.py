"""Exosystem model core: the virtual structure V on SE(3) x R^3.  No FMI here.

Three parts, all with the paper's smoothing filter (26) on their control:

* **Translation** (7)-(8) written in the world frame: o_V' = v_V, v_V' = a_V with
  a_V = R_V chi_V.  The desired a_V is (13) (= (16) for b_r = 0),
  a_Vd = r'' - kv (v_V - r') - kp (o_V - r), and (26) filters a_V towards it:
  a_V'' = Phi = a_Vd'' - k1 (a_V' - a_Vd') - k2 (a_V - a_Vd).  Filtering the world-frame
  a_V rather than the body-frame chi_V keeps the translation independent of R_V, so a zero
  offset is exactly the particle case (11)-(12).
* **Attitude** (6), (9): R_V' = R_V Omega_V^, Omega_V' = I_V^-1 (I_V Omega_V x Omega_V) + T_V,
  with T_V filtered by (26) towards the tracking law that replaces (14):
      Q = R_r^T R_V, e_R = vee(Q - Q^T)/2, e_W = Omega_V - Q^T Omega_r,
      T_Vd = -2 kR e_R - kW e_W - Omega_V x (Q^T Omega_r) + Q^T Omega_r' - I_V^-1 (I_V Omega_V x Omega_V),
  which makes e_W' = -2 kR e_R - kW e_W: almost-global exponential tracking of R_r(t).  For a
  constant R_r and I_V = I it is (14) with the vee map, kR R_V^T vee(E - E^T) - kW Omega_V,
  E = R_r R_V^T.  T_Vd' and T_Vd'' (needed by (26)) are exact, from jets (fltrack/jets.py).
* **Offset** (10): b_V'' = alpha_V, alpha_V filtered by (26) towards (15); the same filter
  function as the translation.

The reference o_r comes from a linear generator (references.py): analytic for a built-in
reference, from inputs for an external one, or, for a formation follower, estimated by a
distributed observer z' = S z + kappa sum_k w_k (z_k - z) from the neighbours' generator
states (inputs): consensus on the virtual structure's reference.  No output depends on a
neighbour input, so rings of followers make no algebraic loop.

Outputs: the target p = o_V + R_V b_V and its derivatives 1-4 (exact: jets of R_V from the
state, Omega_V's derivatives from the filter), r, the generator state, o_V, R_V, b_V.

Co-simulation step: exact (error coordinates and exp(A h), as derived in docs/math.md) when
the agent tracks a known reference with a static attitude and offset (the particle case and
the paper's runs); otherwise RK4 with R_V advanced on SO(3) (RKMK4) in substeps.
"""
from .. import geometry
from .. import jets as J
from ..contract import Params
from ..geometry import all_, any_, branch, dexpinv, inverse3, mul_exp, not_, select
from ..integrators import expm4, expm4_in_range, substeps
from . import references as refs
from .planar import planar_checks
from .interface import GEN_GROUPS, INTERFACE, N_PORTS, PLANAR, PORT_SIZE

N_STATES = INTERFACE.n_states
#: tolerance of the attitude parameters Rr0 and RV0 (geometry.rotation_problem's default)
ROTATION_TOLERANCE = 1e-6
# where the state groups start (exosystem/interface.py, states)
_AT = INTERFACE.state_offsets
TRANS, GEN, ROT, OMEGA, TV, TVR, OFF = (_AT[n] for n in ("oV_world", "gen_c", "RV", "OmegaV_body",
                                                       "TV_body", "TV_rate_body", "bV"))


class ExosystemCore:
    interface = INTERFACE
    n_states = N_STATES
    #: traced by fltrack.build.compiled as functions of their own that the substep's four
    #: stages and the derivatives call (their C written once, not five times; the consensus
    #: and the reference stay inlined: docs/compiled.md, "Build time")
    TRACED_CALLS = ("_attitude_rates", "_offset_rates")

    def __init__(self, params):
        # the checks, all through Params (fltrack.build.compiled records them for the C FMU),
        # in this order; then the constants (_setup)
        p = params if isinstance(params, Params) else Params(params)
        p.require_finite([n for n in INTERFACE.parameters if n not in ("reference", "leader", "dimension")])
        for n in ("k1", "k2", "kv", "kp"):
            p.positive(n, f"gain {n}", "", " for stable error dynamics")
        p.positive("kR", "attitude gain kR")
        p.positive("kW", "angular-rate gain kW")
        p.inertia("IV", "virtual inertia")
        kind = p["reference"]
        p.check("reference", not_(any_([kind == k for k in refs.KINDS])), "unknown reference ",
                True, "; choose one of " + ", ".join(f"{k} ({v})" for k, v in refs.KINDS.items()))
        p.check("ref_radius", p["ref_radius"] < 0.0, "must be >= 0 m, got ", True)
        p.rotation("Rr0", "reference attitude", ROTATION_TOLERANCE)
        axis = p.vec("Rr_axis")
        p.check("Rr_axis", all_([p["Rr_rate"] != 0.0] + [a == 0.0 for a in axis]),
                "a turning reference attitude needs a non-zero axis")
        duration = p["br_duration"]
        p.check("br_duration", duration < 0.0, "must be >= 0 s, got ", True)
        jump = any_([x != y for x, y in zip(p.vec("br0"), p.vec("br1"))])
        p.check("br_duration", all_([jump, duration == 0.0]),
                "br1 differs from br0 but the transition takes 0 s: a jump is not "
                "differentiable, and the filter (26) needs b_r four times differentiable; give "
                "the transition a duration > 0 (or set br1 = br0 for a constant offset)")
        weights = [f"nbr{k}_weight" for k in range(1, N_PORTS + 1)]
        for n in weights:  # the first negative one is named
            p.check(n, p[n] < 0.0, "consensus weights must be >= 0")

        def leader_checks():
            for n in weights:  # the first non-zero one is named
                p.check(n, p[n] != 0.0, "the leader tracks the reference itself and listens to "
                        "no neighbour; set its weights to 0")

        def follower_checks():
            p.check("kappa", not_(p["kappa"] > 0.0), "a follower needs a consensus gain > 0, got ",
                    True)
            p.check("nbr1_weight", all_([p[n] == 0.0 for n in weights]),
                    "a follower needs at least one neighbour (some nbrK_weight > 0)")
            p.check("reference", kind == refs.EXTERNAL, "a follower estimates the leader's "
                    "reference; it cannot also take an external one")
        p.choose("leader", leader_checks, follower_checks)
        p.rotation("RV0", "initial attitude", ROTATION_TOLERANCE)
        p.positive("max_substep", "the substep", "s")
        planar_checks(p)
        self._setup(p)

    def _setup(self, p):
        """The core's constants from the (checked) parameters p (a contract.Params).

        Traced by fltrack.build.compiled with symbols for the parameters, like the equations:
        the structure decided by parameter values (the reference kind, leader or follower,
        the static attitude and offset, an isotropic I_V) is a condition here, and the
        equations choose through geometry.branch/select (for floats: the branch taken)."""
        self.k1, self.k2, self.kv, self.kp = (p[n] for n in ("k1", "k2", "kv", "kp"))
        self.kR, self.kW = p["kR"], p["kW"]
        self.IV = p.sym("IV")
        self.IVinv = inverse3(self.IV)
        self.iso = all_([self.IV[k] == (self.IV[0] if k in (0, 4, 8) else 0.0)
                            for k in range(9)])
        kind = p["reference"]
        w = p["ref_rate"]
        self.rate = w
        self.external = kind == refs.EXTERNAL
        self.reference = refs.builtin(kind, p.vec("ref_center"), p["ref_radius"], w,
                                      p["ref_phase"], p["ref_climb_rate"])
        self.att = refs.AttitudeReference(p.mat("Rr0"), p["Rr_rate"], p.vec("Rr_axis"))
        b0 = p.vec("br0")
        self.offset_ref = refs.OffsetReference(b0, p.vec("br1"), p["br_t0"], p["br_duration"])
        # formation role
        self.leader = p["leader"] != 0
        self.kappa = p["kappa"]
        self.weights = [p[f"nbr{k}_weight"] for k in range(1, N_PORTS + 1)]
        if isinstance(self.weights[0], (float, int)):
            self.ports = [k for k, wk in enumerate(self.weights) if wk]
            self._port_on = None
        else:  # traced: every port, an unused one (weight 0) never in a group
            self.ports = list(range(N_PORTS))
            self._port_on = [wk != 0.0 for wk in self.weights]
        # initial state
        RV0 = p.mat("RV0")
        self.x0 = (list(p.vec("oV0_world")) + list(p.vec("VV0_world"))
                   + list(p.vec("chiV0_world")) + list(p.vec("chiV0_rate_world"))
                   + [v for g in GEN_GROUPS for v in p.vec(f"gen0_{g}")]
                   + list(RV0) + list(p.vec("OmegaV0_body")) + list(p.vec("TV0_body"))
                   + list(p.vec("TV0_rate_body")) + list(p.vec("bV0")) + list(p.vec("bV0_rate"))
                   + list(p.vec("alphaV0")) + list(p.vec("alphaV0_rate")))
        # static parts stay exactly at their initial values (their derivatives are 0)
        self.rot_static = all_([self.att.constant]
                                  + [a == b for a, b in zip(RV0, self.att.R0)]
                                  + [v == 0.0 for v in self.x0[OMEGA:OFF]])
        self.off_static = all_([not_(self.offset_ref.moving)]
                                  + [a == b for a, b in zip(self.x0[OFF:OFF + 3], b0)]
                                  + [v == 0.0 for v in self.x0[OFF + 3:OFF + 12]])
        self.static = all_([self.rot_static, self.off_static])
        #: the co-simulation step is exact (one call over the whole step, no substeps)
        self.exact = all_([self.leader, self.static])
        self.builtin = all_([self.leader, not_(self.external)])  # r from the reference itself
        # R_V b_V and the outputs' tail, constant if static
        R, b = self.x0[ROT:ROT + 9], self.x0[OFF:OFF + 3]
        self._Rb = [R[0] * b[0] + R[1] * b[1] + R[2] * b[2],
                    R[3] * b[0] + R[4] * b[1] + R[5] * b[2],
                    R[6] * b[0] + R[7] * b[1] + R[8] * b[2]]
        self._tail = R + b
        self.max_substep = p["max_substep"]
        self.planar = p["dimension"] == PLANAR
        # translational error dynamics z' = A z, z = (e, e', xi, xi') for the exact step
        self.A = [0.0, 1.0, 0.0, 0.0,
                  -self.kp, -self.kv, 1.0, 0.0,
                  0.0, 0.0, 0.0, 1.0,
                  0.0, 0.0, -self.k2, -self.k1]
        self._phi = {}

    def initial_state(self):
        return list(self.x0)

    # ----------------------------------------------------------------- references
    def generator_at(self, t, x, u):
        """The generator state z: analytic (built-in), from the inputs (external) or the
        observer state (follower)."""
        return branch(self.leader, self._leader_generator, _observer_state, t, x, u)

    def _leader_generator(self, t, x, u):
        return branch(self.external, self._held_generator, self._builtin_generator, t, x, u)

    def _reference_inputs(self, u):
        """The external reference's inputs (position, velocity, acceleration): in 2D their z
        components are not read (0), as a planar block reads the first two elements."""
        return [select(self.planar, 0.0, v) if i % 3 == 2 else v for i, v in enumerate(u[0:9])]

    def _held_generator(self, t, x, u):
        r = self._reference_inputs(u)
        return refs.held_generator(r[0:3], r[3:6], r[6:9])

    def _builtin_generator(self, t, x, u):
        return self.reference.generator(t)

    def reference_at(self, t, x, u):
        """r and its derivatives 1-4 at t."""
        return branch(self.builtin, self._builtin_reference, self._generated_reference, t, x, u)

    def _builtin_reference(self, t, x, u):
        return self.reference(t)

    def _generated_reference(self, t, x, u):
        return refs.derivatives(self.generator_at(t, x, u), self.rate)

    # ----------------------------------------------------------------- filters and laws
    def filtered(self, chain, r):
        """Phi of (26) for a chain (q, q', a, a') tracking r with the law
        a_d = r'' - kv (q' - r') - kp (q - r) (eqs. 13/16 and 15): one function for both."""
        r0, r1, r2, r3, r4 = r
        kv, kp, k1, k2 = self.kv, self.kp, self.k1, self.k2
        out = []
        for i in range(3):
            o, v, c, cd = chain[i], chain[3 + i], chain[6 + i], chain[9 + i]
            chid = r2[i] - kv * (v - r1[i]) - kp * (o - r0[i])
            chid1 = r3[i] - kv * (c - r2[i]) - kp * (v - r1[i])
            chid2 = r4[i] - kv * (cd - r3[i]) - kp * (c - r2[i])
            out.append(chid2 - k1 * (cd - chid1) - k2 * (c - chid))
        return out

    def snap(self, x, r):
        """Phi of the translational filter (the particle case's gamma''')."""
        return self.filtered(x, r)

    def _gyro(self, W):
        """Jet of I_V^-1 (I_V Omega x Omega) from the jet of Omega (None if I_V is isotropic,
        where it vanishes)."""
        if self.iso is True:
            return None
        g = J.const_mat_vec(self.IVinv, J.jcross(J.const_mat_vec(self.IV, W), W))
        if self.iso is False:
            return g
        # traced: 0 if isotropic (the float path's None: 0 + T and TVd - 0 are T and TVd)
        return tuple(tuple(select(self.iso, 0.0, v) for v in gk) for gk in g)

    def attitude_jets(self, t, x):
        """Jets of order 2 of Omega_V, R_V and the law T_Vd, and Phi_T of (26) (= T_V''),
        from the state at t."""
        T = (tuple(x[TV:TV + 3]), tuple(x[TVR:TVR + 3]))
        # Omega_{k+1} = ([gyro(Omega)]_k + T_k) / (k + 1), from Omega' = gyro(Omega) + T_V
        W = [tuple(x[OMEGA:OMEGA + 3])]
        for k in (0, 1):
            g = self._gyro(W)
            gk = g[k] if g is not None else (0.0, 0.0, 0.0)
            W.append(tuple((gk[i] + T[k][i]) / (k + 1) for i in range(3)))
        W = tuple(W)
        Rj = J.rotation_series(tuple(x[ROT:ROT + 9]), W, 2)
        # the reference attitude: R_r(t + s) = R_r(t) exp(s Omega_r^), Omega_r constant
        Rr = self.att(t)
        Om = self.att.omega
        Rr1 = _mul_hat(Rr, Om)
        Rrj = (Rr, Rr1, tuple(0.5 * v for v in _mul_hat(Rr1, Om)))
        Q = J.jmat_t_mat(Rrj, Rj)
        eR = J.vee_skew(Q)
        Wd = J.jmat_t_vec(Q, (Om, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)))
        eW = J.vsub(W, Wd)
        TVd = J.vsub(J.vsub(J.vscale(-2.0 * self.kR, eR), J.vscale(self.kW, eW)), J.jcross(W, Wd))
        g = self._gyro(W)
        if g is not None:
            TVd = J.vsub(TVd, g)
        (d0, d1, d2), (T0, T1) = TVd, T
        phi_T = [2.0 * d2[i] - self.k1 * (T1[i] - d1[i]) - self.k2 * (T0[i] - d0[i])
                 for i in range(3)]
        return W, Rj, TVd, phi_T

    # ----------------------------------------------------------------- model equations
    def neighbours(self, u):
        """The consensus inputs as ([(time stamp, sum of w_k z_k, first)], sum of w_k): ports
        that report the same time are summed first (the generator's flow is linear), in port
        order; a group is counted once, at its first port (first is true there).

        The grouping depends on the inputs, so it goes through geometry.select (traceable by
        fltrack.build.compiled): every port carries the sum over the later ports with its
        stamp, and only a group's first port is used (for floats: the numbers of a dict of
        stamps, summed in port order; a later port of a group carries None, not summed)."""
        ports, on = self.ports, self._port_on
        stamps = [u[9 + k * PORT_SIZE] for k in ports]
        if on is not None:  # traced: every port; an unused one's stamp (nan) matches none
            stamps = [select(used, s, NAN) for used, s in zip(on, stamps)]
        out = []
        for a, k in enumerate(ports):
            used = [] if on is None else [on[a]]
            first = all_([stamps[b] != stamps[a] for b in range(a)] + used) if a else all_(used)
            if first is False:  # floats: counted at an earlier port (a traced one runs on)
                out.append((stamps[a], None, first))
                continue
            acc = [0.0] * refs.N_GEN
            shift = None if on is None else [0.0] * refs.N_GEN
            for b in range(a, len(ports)):
                base = 9 + ports[b] * PORT_SIZE
                wk = self.weights[ports[b]]
                same = stamps[b] == stamps[a]
                zb = u[base + 1:base + PORT_SIZE]
                acc = [select(same, acc[j] + wk * v, acc[j]) for j, v in enumerate(zb)]
                if shift is not None:
                    d = stamps[a] - stamps[b]
                    shift = [select(same, shift[j] + d * wk * v, shift[j]) for j, v in enumerate(zb)]
            if shift is not None:
                # traced: + S sum (t_a - t_b) w_b z_b, exactly 0 (t_b = t_a in a group), so
                # that the traced derivatives with respect to the stamps are those of each
                # port carried by its own stamp (the group's sum is carried by t_a alone)
                acc = [x + y for x, y in zip(acc, refs.generator_rate(shift, self.rate))]
            out.append((stamps[a], acc, first))
        return out, sum(self.weights)

    def _pull(self, pulled, zsum, s):
        """pulled + a neighbour group's generator state carried s seconds by its flow."""
        return [a + b for a, b in zip(pulled, refs.propagate(zsum, self.rate, s))]

    def derivatives(self, t, x, u, nbr=None):
        """dx/dt; nbr: neighbours(u), if already computed."""
        out = [0.0] * N_STATES
        z = self.generator_at(t, x, u)
        r = self.reference_at(t, x, u)
        out[0:9] = x[3:12]
        out[9:12] = self.filtered(x[0:12], r)
        out[GEN:GEN + refs.N_GEN] = branch(self.leader, _no_consensus, self._consensus, t, z, u,
                                           nbr)
        out[ROT:OFF] = branch(self.rot_static, _static_attitude, self._attitude_rates, t, x)
        out[OFF:] = branch(self.off_static, _static_offset, self._offset_rates, t, x)
        return out

    def _consensus(self, t, z, u, nbr):
        """z' = S z + kappa sum_k w_k (z_k - z), each neighbour's z_k carried by the
        generator's own flow from its time stamp to t."""
        groups, wsum = nbr if nbr is not None else self.neighbours(u)
        zr = refs.generator_rate(z, self.rate)
        kappa = self.kappa
        pulled = [-wsum * v for v in z]
        for stamp, zsum, first in groups:
            pulled = geometry.branch(first, self._pull, _unchanged, pulled, zsum, t - stamp)
        return [a + kappa * b for a, b in zip(zr, pulled)]

    def _attitude_rates(self, t, x):
        """d/dt of (R_V, Omega_V, T_V, T_V')."""
        R = x[ROT:ROT + 9]
        w1, w2, w3 = x[OMEGA:OMEGA + 3]
        Rd = []
        for i in (0, 3, 6):
            a, b, c = R[i], R[i + 1], R[i + 2]
            Rd += (b * w3 - c * w2, c * w1 - a * w3, a * w2 - b * w1)
        Wj, _, _, phi_T = self.attitude_jets(t, x)
        return Rd + list(Wj[1]) + list(x[TVR:TVR + 3]) + list(phi_T)

    def _offset_rates(self, t, x):
        """d/dt of (b_V, b_V', alpha_V, alpha_V')."""
        return list(x[OFF + 3:OFF + 12]) + self.filtered(x[OFF:OFF + 12], self.offset_ref(t))

    def outputs(self, t, x, u):
        """target_pos, _vel, _acc, _jerk, _snap, ref_pos, coord_t, coord (21), vs_pos, vs_R,
        vs_offset."""
        z = self.generator_at(t, x, u)
        r = self.reference_at(t, x, u)
        phi = self.filtered(x[0:12], r)
        return branch(self.static, self._static_outputs, self._outputs, t, x, z, r, phi)

    def _static_outputs(self, t, x, z, r, phi):
        Rb = self._Rb
        return ([x[0] + Rb[0], x[1] + Rb[1], x[2] + Rb[2]] + list(x[3:12]) + phi + list(r[0])
                + [t] + list(z) + list(x[0:3]) + self._tail)

    def _outputs(self, t, x, z, r, phi):
        o = list(x[0:12]) + phi                               # o_V and its derivatives 1-4
        return (self._target_derivatives(t, x, o) + list(r[0]) + [t] + list(z) + list(x[0:3])
                + list(x[ROT:ROT + 9]) + list(x[OFF:OFF + 3]))

    def _target_derivatives(self, t, x, o):
        """p = o_V + R_V b_V and its derivatives 1-4 from jets of order 4."""
        Rj = branch(self.rot_static, _static_rotation_jet, self._rotation_jet, t, x)
        bj = branch(self.off_static, _static_offset_jet, self._offset_jet, t, x)
        Rb = J.derivatives(J.jmat_vec(Rj, bj))
        out = []
        for k in range(5):
            out += [o[3 * k + i] + Rb[k][i] for i in range(3)]
        return out

    def _rotation_jet(self, t, x):
        W, _, _, phi_T = self.attitude_jets(t, x)
        # Omega to order 3: Omega_3 = ([gyro]_2 + T_2) / 3 with T_2 = T''/2 = Phi_T/2
        g = self._gyro(W)
        g2 = g[2] if g is not None else (0.0, 0.0, 0.0)
        W3 = W + (tuple((g2[i] + 0.5 * phi_T[i]) / 3.0 for i in range(3)),)
        return J.rotation_series(tuple(x[ROT:ROT + 9]), W3, 4)

    def _offset_jet(self, t, x):
        phib = self.filtered(x[OFF:OFF + 12], self.offset_ref(t))
        return (tuple(x[OFF:OFF + 3]), tuple(x[OFF + 3:OFF + 6]),
                tuple(0.5 * v for v in x[OFF + 6:OFF + 9]),
                tuple(v / 6.0 for v in x[OFF + 9:OFF + 12]), tuple(v / 24.0 for v in phib))

    # ----------------------------------------------------------------- integration
    def transition(self, h):
        """exp(A h) of the translational error dynamics, cached per step size."""
        if not isinstance(h, (float, int)):  # traced (fltrack.build.compiled): no cache
            return expm4(self.A, h)
        phi = self._phi.get(h)
        if phi is None:
            if len(self._phi) > 64:
                self._phi.clear()
            phi = self._phi[h] = expm4(self.A, h)
        return phi

    def exact_constants(self, h):
        """(exp(A h), h within the traced exp(A h)'s range): what exact_step needs of h only
        (the compiled FMU computes it once per step size, as transition caches it)."""
        return self.transition(h), expm4_in_range(self.A, h)

    def step(self, t, h, x, u):
        if self.exact:
            return self.exact_step(t, h, x, u)
        return self._numeric_step(t, h, x, u)

    def exact_step(self, t, h, x, u, P=None):
        """Translation over [t, t + h] through exp(A h) (P, default self.transition(h)) in
        error coordinates e = o_V - r, xi = a_V - a_Vd, which obey e'' + kv e' + kp e = xi,
        xi'' + k1 xi' + k2 xi = 0 whatever r(t) is (static attitude and offset do not move).
        The co-simulation step if self.exact (the compiled FMU's exact step mode: one call
        over the whole step, P cached per step size as here)."""
        ra, rb = branch(self.external, self._external_ends, self._builtin_ends, t, h, u)
        if P is None:
            P = self.transition(h)
        kv, kp = self.kv, self.kp
        out = [0.0] * 12 + x[12:]
        for i in range(3):
            e = x[i] - ra[0][i]
            ed = x[3 + i] - ra[1][i]
            edd = x[6 + i] - ra[2][i]
            eddd = x[9 + i] - ra[3][i]
            xi = edd + kv * ed + kp * e
            xid = eddd + kv * edd + kp * ed
            e2 = P[0] * e + P[1] * ed + P[2] * xi + P[3] * xid
            ed2 = P[4] * e + P[5] * ed + P[6] * xi + P[7] * xid
            xi2 = P[8] * e + P[9] * ed + P[10] * xi + P[11] * xid
            xid2 = P[12] * e + P[13] * ed + P[14] * xi + P[15] * xid
            edd2 = xi2 - kv * ed2 - kp * e2
            eddd2 = xid2 - kv * edd2 - kp * ed2
            out[i] = rb[0][i] + e2
            out[3 + i] = rb[1][i] + ed2
            out[6 + i] = rb[2][i] + edd2
            out[9 + i] = rb[3][i] + eddd2
        return out

    def _extrapolated(self, u, s):
        """The external reference's inputs s seconds after the step's start (quadratic)."""
        za = refs.advance_polynomial(self._held_generator(0.0, None, u), s)
        return list(za[0:3]) + list(za[3:6]) + list(za[6:9]) + list(u[9:])

    def _external_ends(self, t, h, u):
        za = self._held_generator(t, None, u)
        zb = refs.advance_polynomial(za, h)
        return refs.derivatives(za, self.rate), refs.derivatives(zb, self.rate)

    def _builtin_ends(self, t, h, u):
        return self.reference(t), self.reference(t + h)

    def _numeric_step(self, t, h, x, u):
        """RK4 in substeps, R_V advanced as R_V exp(theta^) (RKMK4) with the neighbour and
        external inputs held.  An external reference is extrapolated within the step."""
        n = substeps(h, self.max_substep)
        dt = h / n
        nbr = None if self.leader is True else self.neighbours(u)
        for k in range(n):
            x = self._rkmk4(t + k * dt, dt, x, u, t, nbr)
        return x

    def substep(self, t, h, x, u, t0):
        """One RKMK4 substep over [t, t + h] of the step from t0 (the numerical step makes
        ceil(h/max_substep) of them; the compiled FMU calls this one, traced, in a loop)."""
        return self._rkmk4(t, h, x, u, t0, None if self.leader is True else self.neighbours(u))

    def _rhs(self, s, x, u, t0, nbr):
        u = branch(self.external, self._extrapolated, _held_inputs, u, s - t0)
        return self.derivatives(s, x, u, nbr)

    def _rkmk4(self, t, h, x, u, t0, nbr):
        """One RKMK4 step over the moving part of the state (the static attitude and offset,
        at the end of the state vector, are left as they are)."""
        h2 = 0.5 * h
        rot = self.rot_static is not True  # traced: computed, and chosen at the end
        m = N_STATES if (rot or self.off_static is not True) else ROT
        tail = x[m:]

        def at(theta, y):
            if rot:
                y = list(y)
                y[ROT:ROT + 9] = mul_exp(tuple(x[ROT:ROT + 9]), theta)
            return y

        def omega_alg(theta, W):
            return dexpinv(theta, W) if rot else (0.0, 0.0, 0.0)

        xm = x[:m]
        k1 = self._rhs(t, x, u, t0, nbr)
        W1 = tuple(x[OMEGA:OMEGA + 3])
        th2 = tuple(h2 * w for w in W1)
        y2 = at(th2, [a + h2 * b for a, b in zip(xm, k1)] + tail)
        k2 = self._rhs(t + h2, y2, u, t0, nbr)
        W2 = omega_alg(th2, tuple(y2[OMEGA:OMEGA + 3]))
        th3 = tuple(h2 * w for w in W2)
        y3 = at(th3, [a + h2 * b for a, b in zip(xm, k2)] + tail)
        k3 = self._rhs(t + h2, y3, u, t0, nbr)
        W3 = omega_alg(th3, tuple(y3[OMEGA:OMEGA + 3]))
        th4 = tuple(h * w for w in W3)
        y4 = at(th4, [a + h * b for a, b in zip(xm, k3)] + tail)
        k4 = self._rhs(t + h, y4, u, t0, nbr)
        W4 = omega_alg(th4, tuple(y4[OMEGA:OMEGA + 3]))
        h6 = h / 6.0
        y = [a + h6 * (b + 2.0 * (c + d) + e) for a, b, c, d, e in zip(xm, k1, k2, k3, k4)] + tail
        if rot:
            theta = tuple(h6 * (W1[i] + 2.0 * (W2[i] + W3[i]) + W4[i]) for i in range(3))
            R = mul_exp(tuple(x[ROT:ROT + 9]), theta)
            if self.rot_static is not False:  # traced: a static attitude stays (y's is x's)
                R = [select(self.rot_static, a, b) for a, b in zip(y[ROT:ROT + 9], R)]
            y[ROT:ROT + 9] = R
        return y


def _unchanged(pulled, zsum, s):
    return pulled


NAN = float("nan")
_ZERO3 = (0.0, 0.0, 0.0)


def _observer_state(t, x, u):
    return x[GEN:GEN + refs.N_GEN]


def _no_consensus(t, z, u, nbr):
    return [0.0] * refs.N_GEN


def _static_attitude(t, x):
    return [0.0] * (OFF - ROT)


def _static_offset(t, x):
    return [0.0] * (N_STATES - OFF)


def _static_rotation_jet(t, x):
    return (tuple(x[ROT:ROT + 9]),) + ((0.0,) * 9,) * 4


def _static_offset_jet(t, x):
    return (tuple(x[OFF:OFF + 3]),) + (_ZERO3,) * 4


def _held_inputs(u, s):
    return u


def _mul_hat(R, w):
    """R w^ for a flat 3x3 R and a vector w."""
    w1, w2, w3 = w
    out = []
    for i in (0, 3, 6):
        a, b, c = R[i], R[i + 1], R[i + 2]
        out += (b * w3 - c * w2, c * w1 - a * w3, a * w2 - b * w1)
    return tuple(out)
