"""Scene kind ``bolus``: the enzyme-kinetics example (section ``enzyme_kinetics_eg``, scene
S1; figures ``eg3menten``, ``eg3ini``, ``eg3conc``).

Every field of the paper at once (``reference.coupling``): u, rho0^f, p (upper bound,
``(Pf)`` with ``(cavitation)``), the current solute concentration rho^s (Galerkin: the
bolus is diffusion dominated, the cell Peclet number is measured) and the collagen rho0^c,
Michaelis-Menten ``(enzymekineticseq)`` with Pi = J pi (R7), growth ``(isotropicgrowth)``.
Axisymmetric over the FULL height [0, R0] x [0, H] (the bulb at Z_b = H - 3 mm breaks the
mid-plane symmetry of the constriction). Loads as the constriction: u_r(R0, Z, t) =
-lambda(t) eps(Z) R0, eps = max_strain (1 - |2Z/H - 1|), lambda = min(t / ramp_time, 1);
u_r = 0 on the axis; the centre of the bottom face held axially (section ``pinching``);
the bath p = 0 (upper bound; lower bound rho0^f = rho, R60) on the bathed faces. Solute:
no flux on every face, or ``bath``: rho^s = bath_value there. Initial (figure ``eg3ini``):
rho^s(d) = c_1 - (c_1 - c_0) d / a for d < a, c_0 elsewhere, d the distance to the bulb's
centre; rho0^c = rho0^f = 500 kg/m^3, u = 0.

Mesh: a tensor product of quadrilaterals (Q1), uniform h_bulb on the box [0, e] x
[Z_b - e, Z_b + e] around the bulb (e = refined_extent; the bulb's centre and the axis are
node lines), graded geometrically away from it to h_max, with a node line at Z = H/2 (the
kink of eps).

Oracles of figure ``eg3conc``. (1) The pointwise ODE (no transport, J = 1): d rho^s/dt =
-k_max rho_cell rho^s / (rho^s_m + rho^s), solved exactly, rho^s(t) = rho^s_m W((rho^s_0 /
rho^s_m) exp((rho^s_0 - k_max rho_cell t) / rho^s_m)) (Lambert W), and its backward-Euler
twin at the scene's dt; rho0^c - rho0^c_ini = rho^s_0 - rho^s(t). (2) The bulb with
diffusion and no mechanics, spherically symmetric (finite volumes in d, BE at the same dt):
what the FE converges to as h -> 0; it shows what the ODE misses, the cusp lowered (-1.3 %
at 0.05 s) and the kink fed by the bulb (+24 % of the background's small increase).
Headline (``summary.json``): the collagen range at the report time and where; (rho0^c -
rho0^c_ini) at the nodes against the three (centre, rho^s_0 = 0.5, the kink d = a, the
background; the largest differences, and away from the cusp and the kink); the mass
balance (collagen produced + solute = initial solute + boundary inflow); the cell Peclet
number |v| h / (2 D), v = F M^f / rho0^f, h the longest edge; the axial displacement of
the solute centroid (the ball d < 2a, relative to the solid) against sqrt(D t); max
det F^gc - 1; J = det F at the quadrature points and per element (F-bar constrains only
the element's dilatation: the pointwise J, which the solute's storage J rho^s uses, departs
from 1 by ~1e-4 while the element means stay within 1e-7).
"""

from __future__ import annotations

import numpy as np
from scipy.special import wrightomega

from verification.paper_scenes.schema import Param, SceneFileError, register_kind

FIGURES = ("eg3menten", "eg3ini", "eg3conc")
FACES = ("top", "bottom", "lateral")

SPEC = {
    "model": {
        "coupling": Param("str", "-", choices=("upper", "lower")),
        "cavitation": Param("bool", "-"),
        "kappa_f": Param("float", "Pa", exclusive_minimum=0.0),
        "D_f": Param("float", "s", exclusive_minimum=0.0),
        "rho0_c": Param("float", "kg/m^3", exclusive_minimum=0.0),
        "rho0_f": Param("float", "kg/m^3", exclusive_minimum=0.0,
                        help="initial = saturation = bath concentration"),
        "bathed_faces": Param("list[str]", "-", choices=FACES),
    },
    "geometry": {
        "height": Param("float", "m", exclusive_minimum=0.0),
        "area": Param("float", "m^2", exclusive_minimum=0.0),
        "bulb_radius": Param("float", "m", exclusive_minimum=0.0),
        "bulb_depth": Param("float", "m", exclusive_minimum=0.0,
                            help="distance of the bulb's centre below the upper face"),
    },
    "solute": {
        "centre_value": Param("float", "kg/m^3", exclusive_minimum=0.0),
        "background": Param("float", "kg/m^3", exclusive_minimum=0.0),
        "D": Param("float", "m^2/s", exclusive_minimum=0.0),
        "boundary": Param("str", "-", choices=("no-flux", "bath")),
        "bath_value": Param("float", "kg/m^3", minimum=0.0),
    },
    "reaction": {
        "rho_cell": Param("float", "kg/m^3", minimum=0.0),
        "k_max": Param("float", "1/s", minimum=0.0),
        "rho_s_m": Param("float", "kg/m^3", exclusive_minimum=0.0),
    },
    "load": {
        "max_radial_strain": Param("float", "1", minimum=0.0),
        "ramp_time": Param("float", "s", exclusive_minimum=0.0),
    },
    "mesh": {
        "h_bulb": Param("float", "m", exclusive_minimum=0.0),
        "refined_extent": Param("float", "m", exclusive_minimum=0.0),
        "growth": Param("float", "1", minimum=1.0),
        "h_max": Param("float", "m", exclusive_minimum=0.0),
        "order": Param("int", "1", choices=(1,)),
    },
    "time": {
        "t_end": Param("float", "s", exclusive_minimum=0.0),
        "dt": Param("float", "s", exclusive_minimum=0.0),
        "output_times": Param("list[float]", "s", minimum=0.0),
        "figure_time": Param("float", "s", exclusive_minimum=0.0),
        "scheme": Param("str", "-", choices=("be",)),
    },
    "solver": {
        "method": Param("str", "-", choices=("monolithic", "staggered", "accelerated")),
        "rtol": Param("float", "1", exclusive_minimum=0.0),
        "max_passes": Param("int", "1", minimum=1),
        "linear_solver": Param("str", "-",
                               choices=("superlu", "banded", "pardiso", "amg", "auto"),
                               help="auto: pardiso if installed, else superlu"),
    },
}


# ------------------------------------------------------------------ the oracle
def solute_ode(rho_s0, t: float, *, rho_cell: float, k_max: float, rho_s_m: float):
    """rho^s(t) of d rho^s/dt = -k_max rho_cell rho^s / (rho^s_m + rho^s), rho^s(0) =
    rho_s0 (kg/m^3, array): rho^s_m ln(rho^s/rho^s_0) + rho^s - rho^s_0 = -k_max rho_cell t,
    solved by rho^s = rho^s_m W((rho^s_0/rho^s_m) exp((rho^s_0 - k_max rho_cell t)/rho^s_m))
    (Lambert W), evaluated as the Wright omega function of the logarithm of the argument
    (no overflow); rho_s0 > 0."""
    s0 = np.asarray(rho_s0, float)
    return rho_s_m * wrightomega(np.log(s0 / rho_s_m) + (s0 - k_max * rho_cell * t) / rho_s_m).real


def solute_ode_be(rho_s0, dt: float, steps: int, *, rho_cell: float, k_max: float,
                  rho_s_m: float):
    """The backward-Euler twin of :func:`solute_ode`: per step s + dt K s / (rho^s_m + s)
    = s_n (K = k_max rho_cell), the positive root of s^2 + (rho^s_m + dt K - s_n) s -
    rho^s_m s_n = 0."""
    s = np.asarray(rho_s0, float).copy()
    for _ in range(steps):
        b = rho_s_m + dt * k_max * rho_cell - s
        s = 2.0 * rho_s_m * s / (b + np.sqrt(b * b + 4.0 * rho_s_m * s))   # no cancellation
    return s


def spherical_reference(*, radius: float, centre_value: float, background: float, D: float,
                        dt: float, steps: int, rho_cell: float, k_max: float, rho_s_m: float,
                        extent: float, dr: float):
    """(d, rho0^c - rho0^c_ini) of the bulb with diffusion and no mechanics: the solute
    balance d rho^s/dt = D (rho^s'' + 2 rho^s'/d) + pi^s in the ball d < extent (spherical
    symmetry: the bulb on the axis, exact while sqrt(D t) << the distance to the nearest
    face; no flux at d = extent), finite volumes of width dr on nodes d_i = i dr, BE at the
    scene's dt with Newton per step; collagen d rho0^c/dt = -pi^s at each node. The FE's
    collagen should converge to it as h -> 0 (the ODE oracle has no diffusion)."""
    import scipy.sparse as sp
    from scipy.sparse.linalg import spsolve

    d = np.arange(int(round(extent / dr)) + 1) * dr
    faces = np.concatenate([[0.0], 0.5 * (d[:-1] + d[1:]), [d[-1]]])
    V = (faces[1:] ** 3 - faces[:-1] ** 3) / 3.0                  # per steradian
    T = D * faces[1:-1] ** 2 / dr
    diag = np.zeros(d.size)
    diag[:-1] += T
    diag[1:] += T
    L = sp.diags([diag, -T, -T], [0, 1, -1], format="csc")
    K, m = k_max * rho_cell, rho_s_m
    s = initial_solute(d, radius=radius, centre_value=centre_value, background=background)
    c = np.zeros_like(s)
    for _ in range(steps):
        s_n = s.copy()
        for _ in range(30):
            R = V * (s - s_n) / dt + L @ s + V * K * s / (m + s)
            ds = spsolve(sp.diags(V / dt + V * K * m / (m + s) ** 2, format="csc") + L, -R)
            s = s + ds
            if np.max(np.abs(ds)) <= 1e-14 * centre_value:
                break
        c = c + dt * K * s / (m + s)
    return d, c


def initial_solute(d, *, radius: float, centre_value: float, background: float):
    """rho^s_0(d) = c_1 - (c_1 - c_0) d / a for d < a, c_0 elsewhere (figure ``eg3ini``)."""
    d = np.asarray(d, float)
    return np.where(d < radius, centre_value - (centre_value - background) * d / radius,
                    background)


def collagen_source(rho_s, *, rho_cell: float, k_max: float, rho_s_m: float):
    """Pi^c(rho^s) = k_max rho_cell rho^s / (rho^s_m + rho^s), kg/m^3/s (J = 1; figure
    ``eg3menten``)."""
    from reference.sources import michaelis_menten

    return michaelis_menten(rho_s=rho_s, rho_cell=rho_cell, k_max=k_max, rho_s_m=rho_s_m).c


# ------------------------------------------------------------------ the mesh
def graded(length: float, h0: float, growth: float, h_max: float) -> np.ndarray:
    """Element sizes covering ``length`` from the side of an element of size h0: h0 g,
    h0 g^2, ... capped at h_max, scaled to sum to ``length`` (the count whose sum is
    closest to it)."""
    sizes, h = [], h0
    while sum(sizes) < length:
        h = min(h * growth, h_max)
        sizes.append(h)
    s = np.array(sizes)
    if s.size > 1 and abs(s[:-1].sum() - length) < abs(s.sum() - length):
        s = s[:-1]
    return s * (length / s.sum())


def mesh_coordinates(*, radius: float, height: float, z_bulb: float, h_bulb: float,
                     extent: float, growth: float, h_max: float):
    """(r, z) node coordinates of the tensor mesh of the module docstring."""
    n = int(np.ceil(extent / h_bulb - 1e-9))
    h = extent / n
    r = np.concatenate([h * np.arange(n + 1),
                        extent + np.cumsum(graded(radius - extent, h, growth, h_max))])
    mirrored = z_bulb < height / 2           # grade towards the far side through H/2
    zb = height - z_bulb if mirrored else z_bulb
    above = zb + extent + np.cumsum(graded(height - zb - extent, h, growth, h_max))
    seg = graded(zb - extent - height / 2, h, growth, h_max)
    below = zb - extent - np.cumsum(seg)
    n0 = int(np.ceil(height / 2 / min(seg[-1] * growth, h_max) - 1e-9))
    z = np.concatenate([np.linspace(0.0, height / 2, n0 + 1), below[::-1][1:],
                        [zb - extent], zb + h * np.arange(-n + 1, n + 1), above])
    z[0], z[-1], r[-1] = 0.0, height, radius
    return r, (height - z[::-1] if mirrored else z)


# ------------------------------------------------------------------ checks
def dt_grid(scene) -> np.ndarray:
    t_end, dt = scene.value("time", "t_end"), scene.value("time", "dt")
    return np.linspace(0.0, t_end, int(round(t_end / dt)) + 1)


def _check(scene) -> None:
    f = scene.path
    g, m, mesh = scene.values("geometry"), scene.values("model"), scene.values("mesh")
    R0 = float(np.sqrt(g["area"] / np.pi))
    zb = g["height"] - g["bulb_depth"]
    e = mesh["refined_extent"]
    if e < g["bulb_radius"]:
        raise SceneFileError(f"{f}: mesh.refined_extent = {e} m must cover the bulb "
                             f"(geometry.bulb_radius = {g['bulb_radius']} m)")
    if e >= R0 or zb - e <= 0.0 or zb + e >= g["height"]:
        raise SceneFileError(f"{f}: the refined box [0, {e}] x [{zb - e:.6g}, {zb + e:.6g}] m "
                             f"around the bulb must lie inside [0, {R0:.6g}] x [0, "
                             f"{g['height']}] m (mesh.refined_extent, geometry.bulb_depth)")
    if zb - e < g["height"] / 2 < zb + e:
        raise SceneFileError(f"{f}: the refined box around the bulb contains the mid-plane "
                             f"Z = H/2 (the load's kink); reduce mesh.refined_extent or move "
                             f"geometry.bulb_depth")
    if mesh["h_bulb"] > e or mesh["h_max"] < mesh["h_bulb"]:
        raise SceneFileError(f"{f}: expected mesh.h_bulb <= mesh.refined_extent and "
                             f"mesh.h_bulb <= mesh.h_max")
    if not m["bathed_faces"]:
        raise SceneFileError(f"{f}: model.bathed_faces: expected at least one of {list(FACES)}")
    s = scene.values("solute")
    if s["centre_value"] < s["background"]:
        raise SceneFileError(f"{f}: solute.centre_value must be >= solute.background")
    t = scene.values("time")
    n = t["t_end"] / t["dt"]
    if t["dt"] > t["t_end"] or abs(n - round(n)) > 1e-9 * n:
        raise SceneFileError(f"{f}: time.t_end / time.dt = {n:.6g} must be a whole number "
                             f"of steps")
    steps = dt_grid(scene)
    for key in ("output_times", "figure_time"):
        for v in np.atleast_1d(t[key]):
            if v > t["t_end"] * (1 + 1e-12) or np.min(np.abs(steps - v)) > 1e-9 * t["t_end"]:
                raise SceneFileError(f"{f}: time.{key} = {v} s is not a step time (steps of "
                                     f"{t['dt']} s to {t['t_end']} s)")
    bad = [x for x in scene.meta.get("figures", []) if x not in FIGURES]
    if bad:
        raise SceneFileError(f"{f}: [scene] figures: unknown {bad}; a bolus scene draws "
                             f"{list(FIGURES)}")
    if scene.value("solver", "linear_solver") == "pardiso":
        from reference.fem.linsolve import pardiso_available
        if not pardiso_available():
            raise SceneFileError(f"{f}: solver.linear_solver = 'pardiso' but pypardiso is not "
                                 f"installed (pip install growthref[pardiso])")


# ------------------------------------------------------------------ the kind
class BolusKind:
    """Build, observe and report a bolus scene (module docstring)."""

    REFINE = {"h_bulb": "size", "h_max": "size"}
    """The mesh parameters a refinement study varies (``bands``)."""

    def __init__(self, scene):
        import skfem

        from reference.coupling.problem import Constraint, CoupledProblem
        from reference.coupling.species import MichaelisMenten, Solute
        from verification.constriction import load_factor, strain_profile

        self.scene = scene
        m, g, s, ld, mesh = (scene.values(k) for k in ("model", "geometry", "solute", "load",
                                                       "mesh"))
        self.rxn = scene.values("reaction")
        H, R0 = g["height"], float(np.sqrt(g["area"] / np.pi))
        self.H, self.R0, self.a = H, R0, g["bulb_radius"]
        self.z_bulb = H - g["bulb_depth"]
        self.D, self.rho, self.c_ini = s["D"], m["rho0_f"], m["rho0_c"]
        self.solute = s
        r, z = mesh_coordinates(radius=R0, height=H, z_bulb=self.z_bulb, h_bulb=mesh["h_bulb"],
                                extent=mesh["refined_extent"], growth=mesh["growth"],
                                h_max=mesh["h_max"])
        self.h_bulb = float(r[1] - r[0])
        self.mesh_size = (r.size - 1, z.size - 1)
        from reference.mechanics import TissueModel, WLCCollagen
        model = TissueModel(WLCCollagen(), fluid=m["coupling"], kappa_f=m["kappa_f"],
                            cavitation=m["cavitation"])
        tol = 1e-9 * H
        where = {"top": lambda X: np.abs(X[1] - H) < tol,
                 "bottom": lambda X: np.abs(X[1]) < tol,
                 "lateral": lambda X: np.abs(X[0] - R0) < tol}
        faces = tuple(m["bathed_faces"])
        cons = [Constraint("u", lambda X: X[0] < tol, 0.0, 0),
                Constraint("u", lambda X: (X[0] < tol) & (np.abs(X[1]) < tol), 0.0, 1),
                Constraint("u", where["lateral"],
                           lambda X, t: -load_factor(t, ld["ramp_time"]) * strain_profile(
                               X[1], height=H, max_strain=ld["max_radial_strain"]) * R0, 0)]
        held = ("p", 0.0) if m["coupling"] == "upper" else ("rho0_f", self.rho)
        cons += [Constraint(held[0], where[fc], held[1]) for fc in faces]
        if s["boundary"] == "bath":
            cons += [Constraint("rho_s", where[fc], s["bath_value"]) for fc in faces]
        self.problem = CoupledProblem(
            mesh=skfem.MeshQuad.init_tensor(r, z), geometry="axisymmetric",
            order=mesh["order"], model=model, D_f=m["D_f"],
            fields={"rho0_c": self.c_ini, "rho0_c_ini": self.c_ini, "rho0_f_sat": self.rho},
            constraints=cons, solute=Solute(D=self.D, rho_ref=s["centre_value"]),
            collagen=True, reactions=(MichaelisMenten(**self.rxn),))
        pb, a = self.problem, self.problem.asm
        self.d_q = np.hypot(a.X[0], a.X[1] - self.z_bulb)             # (e, q)
        p, t = pb.mesh.p, pb.mesh.t
        edges = [np.linalg.norm(p[:, t[i]] - p[:, t[(i + 1) % 4]], axis=0) for i in range(4)]
        self.h_e = np.max(edges, axis=0)                                # longest edge (e,)
        sol = scene.values("solver")
        self.solver = sol["method"]
        ls = sol["linear_solver"]
        if ls == "auto":
            from reference.fem.linsolve import pardiso_available
            ls = "pardiso" if pardiso_available() else "superlu"
        self.options = {"linear_solver": ls, "rtol": sol["rtol"]}
        if sol["method"] != "monolithic":
            self.options["max_passes"] = sol["max_passes"]

    # -------------------------------------------------------------- the run
    def rho_s0(self, R, Z):
        """The initial solute at reference points (kg/m^3)."""
        return initial_solute(np.hypot(R, Z - self.z_bulb), radius=self.a,
                              centre_value=self.solute["centre_value"],
                              background=self.solute["background"])

    def initial_state(self) -> np.ndarray:
        return self.problem.initial_state(rho0_f=self.rho, rho0_c=self.c_ini,
                                          rho_s=lambda X: self.rho_s0(X[0], X[1]))

    def times(self) -> np.ndarray:
        return dt_grid(self.scene)

    def mesh_record(self) -> dict:
        mm = self.scene.values("mesh")
        return {"kind": "axisymmetric full height [0, R0] x [0, H], tensor quadrilaterals "
                        "graded from the bulb", "n_r": self.mesh_size[0],
                "n_z": self.mesh_size[1], "order": mm["order"], "h_bulb_m": self.h_bulb,
                "refined_extent_m": mm["refined_extent"],
                "n_elements": int(self.problem.mesh.t.shape[1]),
                "unknowns": int(self.problem.layout.size), "R0_m": self.R0, "H_m": self.H,
                "bulb_centre_m": [0.0, self.z_bulb]}

    def _at_q(self, nodal):
        a = self.problem.asm
        return np.einsum("eqa,ea->eq", a.N, nodal[self.problem.sdofs])

    def transport_measures(self, x):
        """(cell Peclet |v| h_e / (2 D) per element (max over its points), the ratio
        int |advective| / int |diffusive| solute flux over the bulb d < a): v = F M^f /
        rho0^f the fluid's velocity relative to the solid, advective (J rho^s / rho0^f)
        M^f and diffusive J D C^-1 GRAD rho^s the pulled-back fluxes of the solute balance."""
        pb, a = self.problem, self.problem.asm
        parts = pb.layout.split(x)
        F3 = a.deformation_gradient(parts["u"])
        F, J = F3[..., :2, :2], np.linalg.det(F3)
        M = pb.flux(x)
        rho_q, rs_q = self._at_q(parts["rho0_f"]), self._at_q(parts["rho_s"])
        v = np.einsum("eqij,eqj->eqi", F, M) / rho_q[..., None]
        pe = np.max(np.linalg.norm(v, axis=-1), axis=1) * self.h_e / (2.0 * self.D)
        gs = np.einsum("eqad,ea->eqd", a.G, parts["rho_s"][pb.sdofs])
        Ci = np.linalg.inv(np.einsum("eqki,eqkj->eqij", F, F))
        diff = np.linalg.norm(self.D * J[..., None] * np.einsum("eqij,eqj->eqi", Ci, gs), axis=-1)
        adv = np.linalg.norm((J * rs_q / rho_q)[..., None] * M, axis=-1)
        bulb = a.w * (self.d_q < self.a)
        return pe, float(np.sum(bulb * adv) / max(np.sum(bulb * diff), np.finfo(float).tiny))

    def observe(self, x: np.ndarray, t: float, ctx, rec) -> dict:
        """The history scalars at a converged state (SI; masses per radian)."""
        pb, a = self.problem, self.problem.asm
        parts = pb.layout.split(x)
        J = np.linalg.det(a.deformation_gradient(parts["u"]))
        Js = J * self._at_q(parts["rho_s"])
        dc = parts["rho0_c"] - self.c_ini
        ball = a.w * (self.d_q < 2.0 * self.a)
        pe, ratio = self.transport_measures(x)
        out = {"t": t, "load_factor": min(t / self.scene.value("load", "ramp_time"), 1.0),
               "solute_mass": float(np.sum(a.w * Js)),
               "collagen_produced": float(np.sum(a.w * self._at_q(dc))),
               "solute_inflow": 0.0,
               "solute_centroid_z": float(np.sum(ball * a.X[1] * Js) / np.sum(ball * Js)),
               "collagen_increase_max": float(np.max(dc)),
               "collagen_increase_min": float(np.min(dc)),
               "peclet_max": float(np.max(pe)),
               "peclet_bulb_max": float(np.max(pe[np.min(self.d_q, axis=1) < self.a])),
               "advective_to_diffusive_bulb": ratio,
               "J_min": float(np.min(J)), "J_max": float(np.max(J)),
               "iterations": 0 if rec is None else int(rec.iterations)}
        d = pb.constrained["rho_s"]
        if ctx is not None and d.size:
            # the reaction of the replaced rows (the weak balance without its boundary
            # term): the inflow through the bath faces over the (last sub-)step
            out["solute_inflow"] = float(ctx.dt * np.sum(
                pb._assembled(x, ctx, ("rho_s",))["rho_s"][d]))
        return out

    # ------------------------------------------------------------ fields
    def fields(self, x: np.ndarray) -> tuple[np.ndarray, list, dict, dict]:
        """(points (n, 3), cells, point_data, cell_data) for VTU: nodal u, rho0^f, p, rho^s,
        rho0^c, rho0^c - rho0^c_ini, the initial rho^s; element means of J and the cell
        Peclet number. Points (R, Z, 0), SI units."""
        pb, a = self.problem, self.problem.asm
        parts = pb.layout.split(x)
        P = pb.mesh.p
        pts = np.zeros((P.shape[1], 3))
        pts[:, :2] = P.T
        u = np.zeros_like(pts)
        u[:, :2] = parts["u"].reshape(-1, 2)
        J = np.linalg.det(a.deformation_gradient(parts["u"]))
        w = a.w / a.w.sum(axis=1, keepdims=True)
        pe, _ = self.transport_measures(x)
        point = {"displacement": u, "rho0_f": parts["rho0_f"], "p": parts["p"],
                 "rho_s": parts["rho_s"], "rho0_c": parts["rho0_c"],
                 "collagen_increase": parts["rho0_c"] - self.c_ini,
                 "rho_s_initial": self.rho_s0(P[0], P[1])}
        cell = {"J": np.einsum("eq,eq->e", w, J), "peclet": pe}
        cells = [("quad", pb.mesh.t[:4].T.astype(np.int64))]
        return pts, cells, point, {k: [v] for k, v in cell.items()}

    UNITS = {"displacement": "m", "rho0_f": "kg/m^3", "p": "Pa", "rho_s": "kg/m^3",
             "rho0_c": "kg/m^3", "collagen_increase": "kg/m^3", "rho_s_initial": "kg/m^3",
             "J": "1", "peclet": "1"}

    # ------------------------------------------------------------ report
    def _fields_near(self, fields_at: dict, t: float):
        keys = [k for k in fields_at if abs(k - t) <= 1e-9 * max(1.0, t)]
        return fields_at[keys[0]] if keys else None

    def oracle_comparison(self, pts, increase, t: float) -> dict:
        """(rho0^c - rho0^c_ini) at the nodes against the ODE oracle, its BE twin and the
        spherical reference with diffusion (module docstring), at the bulb's centre, the
        node nearest rho^s_0 = 0.5 and the kink d = a (on the axis above the centre), in
        the background (the axis at H/2), and the largest differences."""
        R, Z = pts[:, 0], pts[:, 1]
        s0 = self.rho_s0(R, Z)
        dt = self.scene.value("time", "dt")
        n = int(round(t / dt))
        ode = s0 - solute_ode(s0, t, **self.rxn)
        be = s0 - solute_ode_be(s0, dt, n, **self.rxn)
        d = np.hypot(R, Z - self.z_bulb)
        d1, c1 = self.reference_1d(t)
        ref = np.interp(d, d1, c1)
        rel = {"ode": increase / ode - 1.0, "ode_be": increase / be - 1.0,
               "reference_1d": increase / ref - 1.0}
        axis = np.flatnonzero((R < 1e-9 * self.H) & (Z >= self.z_bulb))
        mid = np.flatnonzero(R < 1e-9 * self.H)
        picks = {"centre": axis[np.argmin(d[axis])],
                 "rho_s0_0.5": axis[np.argmin(np.abs(s0[axis] - 0.5))],
                 "kink": axis[np.argmin(np.abs(d[axis] - self.a))],
                 "background": mid[np.argmin(np.abs(Z[mid] - self.H / 2))]}

        def at(i):
            return {"where_m": [float(R[i]), float(Z[i])], "rho_s0": float(s0[i]),
                    "fe": float(increase[i]), "ode": float(ode[i]), "ode_be": float(be[i]),
                    "reference_1d": float(ref[i]),
                    **{f"rel_diff_{k}": float(v[i]) for k, v in rel.items()}}

        def worst(r, mask):
            i = np.flatnonzero(mask)[np.argmax(np.abs(r[mask]))]
            return {"value": float(r[i]), "where_m": [float(R[i]), float(Z[i])],
                    "rho_s0": float(s0[i])}
        delta = float(max(3.0 * np.sqrt(self.D * t), 2.0 * self.h_bulb))
        smooth = (d > delta) & (np.abs(d - self.a) > delta)
        every = np.ones(d.size, dtype=bool)
        return {**{k: at(i) for k, i in picks.items()},
                "max_rel_diff_ode": worst(rel["ode"], every),
                "max_rel_diff_ode_be": worst(rel["ode_be"], every),
                "max_rel_diff_reference_1d_near_bulb": worst(rel["reference_1d"], d < 2 * self.a),
                "away_from_cusp_and_kink": {"distance_m": delta,
                                            "max_rel_diff_ode": worst(rel["ode"], smooth),
                                            "max_rel_diff_ode_be": worst(rel["ode_be"], smooth)},
                "reference_1d_grid": {"dr_m": float(d1[1]), "extent_m": float(d1[-1])}}

    def reference_1d(self, t: float):
        """:func:`spherical_reference` of this scene at time t (the scene's dt), in the ball
        reaching the nearest face, dr = min(0.5 um, h_bulb / 10)."""
        dt = self.scene.value("time", "dt")
        return spherical_reference(
            radius=self.a, centre_value=self.solute["centre_value"],
            background=self.solute["background"], D=self.D, dt=dt, steps=int(round(t / dt)),
            extent=min(self.R0, self.z_bulb, self.H - self.z_bulb),
            dr=min(0.5e-6, self.h_bulb / 10), **self.rxn)

    def headline(self, fields_at: dict, history: dict) -> dict:
        """Headline quantities (module docstring) from the fields and the history."""
        t_fig = self.scene.value("time", "figure_time")
        h = {k: np.asarray(v, float) for k, v in history.items()}
        i = int(np.argmin(np.abs(h["t"] - t_fig)))
        out: dict = {"report_time_s": t_fig}
        fr = self._fields_near(fields_at, t_fig)
        if fr is not None:
            pts, _, point, cell = fr
            inc = np.asarray(point["collagen_increase"])
            out["collagen"] = _extremes(np.asarray(point["rho0_c"]), pts[:, :2], "kg/m^3")
            out["collagen_increase"] = _extremes(inc, pts[:, :2], "kg/m^3")
            out["oracle"] = self.oracle_comparison(pts, inc, t_fig)
            out["max_det_Fgc_minus_1"] = float(np.max(point["rho0_c"]) / self.c_ini - 1.0)
            out["J"] = {"element_mean_min": float(np.min(cell["J"][0])),
                        "element_mean_max": float(np.max(cell["J"][0]))}
        out.setdefault("J", {}).update(quadrature_min=float(h["J_min"][i]),
                                       quadrature_max=float(h["J_max"][i]))
        s_init = h["solute_mass"][0]
        inflow = float(np.sum(h["solute_inflow"][:i + 1]))
        defect = h["collagen_produced"][i] + h["solute_mass"][i] - s_init - inflow
        out["mass"] = {"initial_solute": s_init, "solute": float(h["solute_mass"][i]),
                       "collagen_produced": float(h["collagen_produced"][i]),
                       "boundary_inflow": inflow, "relative_error": float(defect / s_init),
                       "unit": "kg per radian"}
        exact = (self.solute["background"] * self.R0**2 * self.H / 2.0
                 + (self.solute["centre_value"] - self.solute["background"]) * self.a**3 / 6.0)
        out["initial_solute"] = {"mass_per_radian": s_init, "exact_per_radian": exact,
                                 "relative_difference": float(s_init / exact - 1.0)}
        f0 = self._fields_near(fields_at, 0.0)
        if f0 is not None:
            out["initial_solute"].update(min=float(np.min(f0[2]["rho_s"])),
                                         max=float(np.max(f0[2]["rho_s"])))
        k = int(np.argmax(h["peclet_max"][:i + 1]))
        out["peclet"] = {"max": float(h["peclet_max"][k]), "at_time_s": float(h["t"][k]),
                         "bulb_max": float(np.max(h["peclet_bulb_max"][:i + 1])),
                         "advective_to_diffusive_bulb":
                             float(np.max(h["advective_to_diffusive_bulb"][:i + 1])),
                         "definition": "|F M^f / rho0^f| h / (2 D), h the longest edge"}
        dz = float(h["solute_centroid_z"][i] - h["solute_centroid_z"][0])
        L = float(np.sqrt(self.D * t_fig))
        out["solute_centroid"] = {"dz_m": dz, "sqrt_Dt_m": L, "ratio": dz / L}
        out["iterations_per_step"] = {"median": float(np.median(h["iterations"][1:])),
                                      "max": int(np.max(h["iterations"][1:]))}
        return out

    def figures(self, out_dir, fields_at: dict, history: dict, caption: str) -> list[str]:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        import matplotlib.tri as mtri

        from verification.convergence import save_figure_atomic

        t_fig = self.scene.value("time", "figure_time")
        written = []
        for label in self.scene.meta.get("figures", []):
            fr = self._fields_near(fields_at, t_fig)     # eg3ini: its rho_s_initial
            if label != "eg3menten" and fr is None:
                continue
            n_ax = {"eg3menten": 1, "eg3ini": 2, "eg3conc": 3}[label]
            fig, axes = plt.subplots(1, n_ax, figsize=(4.5 * n_ax, 4.8))
            if label == "eg3menten":
                s = np.linspace(0.0, 1.0, 201)
                axes.plot(s, collagen_source(s, **self.rxn))
                for v in (self.solute["background"], self.rxn["rho_s_m"],
                          self.solute["centre_value"]):
                    axes.plot([v], collagen_source(v, **self.rxn), "o")
                axes.set_xlabel("rho^s (kg/m^3)")
                axes.set_ylabel("Pi^c (kg/m^3/s)")
                axes.set_title("eg3menten: collagen source (enzymekineticseq)", fontsize=10)
            else:
                pts, cells, point, _ = fr
                if label == "eg3ini":
                    val, name = np.asarray(point["rho_s_initial"]), "rho^s at t = 0 (kg/m^3)"
                else:
                    val, name = np.asarray(point["rho0_c"]), f"rho0^c at t = {t_fig:g} s (kg/m^3)"
                q = cells[0][1]
                tri = mtri.Triangulation(1e3 * pts[:, 0], 1e3 * pts[:, 1],
                                         np.vstack([q[:, [0, 1, 2]], q[:, [0, 2, 3]]]))
                for ax, zoom in zip(axes, (False, True)):
                    c = ax.tripcolor(tri, val, shading="gouraud", cmap="viridis")
                    if zoom:
                        w = 2e3 * self.a
                        ax.set_xlim(0, w)
                        ax.set_ylim(1e3 * self.z_bulb - w, 1e3 * self.z_bulb + w)
                        ax.set_aspect("equal")
                    ax.set_xlabel("R (mm)")
                    ax.set_ylabel("Z (mm)")
                fig.colorbar(c, ax=axes[1], label=name, format="%.3f")
                axes[0].set_title(f"{label}: {self.scene.name}", fontsize=10)
                axes[1].set_title("near the bulb", fontsize=10)
                if label == "eg3conc":
                    self._axis_profile(axes[2], pts, np.asarray(point["collagen_increase"]),
                                       t_fig)
            fig.text(0.01, 0.01, caption, fontsize=6, wrap=True)
            fig.tight_layout(rect=(0, 0.05, 1, 1))
            path = str(out_dir / f"{label}.png")
            save_figure_atomic(fig, path)
            plt.close(fig)
            written.append(path)
        return written

    def _axis_profile(self, ax, pts, increase, t: float) -> None:
        """rho0^c - rho0^c_ini on the axis near the bulb: the FE nodes, the ODE oracle and
        the spherical reference with diffusion."""
        on = np.flatnonzero((pts[:, 0] < 1e-9 * self.H)
                            & (np.abs(pts[:, 1] - self.z_bulb) < 2 * self.a))
        on = on[np.argsort(pts[on, 1])]
        Z = pts[on, 1]
        s0 = self.rho_s0(0.0 * Z, Z)
        d1, c1 = self.reference_1d(t)
        ax.plot(1e3 * Z, increase[on], "o", ms=3, label="FE nodes")
        ax.plot(1e3 * Z, s0 - solute_ode(s0, t, **self.rxn), "-", label="ODE (no transport)")
        ax.plot(1e3 * Z, np.interp(np.abs(Z - self.z_bulb), d1, c1), "--",
                label="1D spherical, with diffusion")
        ax.set_xlabel("Z on the axis (mm)")
        ax.set_ylabel("rho0^c - rho0^c_ini (kg/m^3)")
        ax.set_title(f"axis, t = {t:g} s", fontsize=10)
        ax.legend(fontsize=7)


def _extremes(values: np.ndarray, where: np.ndarray, unit: str) -> dict:
    i, j = int(np.argmax(values)), int(np.argmin(values))
    return {"max": float(values[i]), "where_max_m": where[i].tolist(),
            "min": float(values[j]), "where_min_m": where[j].tolist(), "unit": unit}


register_kind("bolus", SPEC, BolusKind, _check)
