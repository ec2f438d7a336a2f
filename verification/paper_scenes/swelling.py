"""Scene kind ``swelling``: the tendon immersed in a nutrient-rich bath grows by collagen
production (section ``swelling``; scene S6), with the readings the paper leaves open as
options reported side by side.

Equations (section ``swelling``, on Omega_0, unknowns u, rho0^f, p, rho0^c):

- momentum: the lower bound ``(equalpr)``, P = P^c + (P^c : F / 3) F^-T (R14), collagen
  ``(wlcmeq)`` with the mass-specific energy (R2) on F^e = F (F^g)^-1;
- fluid: d rho0^f/dt = Pi^f - DIV M^f, M^f = D^f J GRAD p (R11);
- collagen: d rho0^c/dt = Pi^c (M^c = 0);
- reactions: Pi^f = -k^f (rho0^f - rho0^f_ini), Pi^c = -Pi^f
  (``reference.coupling.species.FirstOrderFluid``);
- initial state: rho0^c = 500, rho0^f = 400 = rho0^f_sat, u = 0; bath rho^f = 410 kg/m^3
  on the current boundary (section ``swelling``).

Options (``[model]``; what the paper does not decide, register R93):

- ``flux_driver``: ``"LB-a"`` p = tr(sigma^c)/3 of ``(equalpr)`` (R14: "the fluid response
  is defined by (equalpr)"); ``"LB-c"`` p = h(J^*) of ``(Pf)``, the fluid's own stress, J^* =
  det F rho0_sat / rho0^f (the text's "pressure difference, induced by the
  concentration difference"; note N3 of docs/paper-vs-ours.md); the momentum balance is
  ``(equalpr)`` in both.
- ``growth``: ``"collagen-only"`` F^g = F^gc (R14: the lower bound's stress does not see the
  fluid); ``"product"`` F^g = F^gc F^gf with F^gf of ``(saturation)`` (R16).
- ``bath``: ``"current"`` rho^f = 410 on the current boundary as printed (R60): LB-a holds
  rho0^f_a = J_a 410 at the bathed nodes (``Constraint(current=True)``), LB-c holds its p at
  h(rho0_sat / 410) (the upper bound's bath rows); ``"reference"`` rho0^f = 410 on the
  reference boundary.
- ``storage``: ``"consistent"`` the fluid and collagen balances' storage with the consistent
  mass and the reaction sources at the quadrature points; ``"lumped"`` the row-sum lumped
  mass and the sources at the nodes (``CoupledProblem(storage="lumped")``: no undershoot of
  rho0^f below 400 next to a held bath where there is no transport, R93). A discretisation
  choice, not a reading: the paper does not say which its FEAP elements use.

Geometry: the quarter meridian [0, R0] x [H/2, H] (u_Z = 0 and no flux on the mid-plane,
u_r = 0 on the axis, traction-free elsewhere: free swelling), the mesh graded geometrically
toward the bathed faces. Time: BE, ``dt`` to ``t_switch`` (the transport stage), then
``dt_late`` to ``t_end``.

Recorded (``history``, SI, full tendon: the quarter's per-radian integrals times 2 x 2 pi):
the volume V = int J dV_0, the fluid and collagen masses, the bath inflow and the sink's
consumption in each step, the axis and rim values at the mid-plane, the top and lateral
displacements. Headline: V(t_switch)/V0 - 1, (V(t_end) - V(t_switch))/V0, V(t_end)/V0 - 1
next to the paper's 1.6 %, 6.8 %, 8.4 %; collagen min/max and where at t_end next to
585-626 kg/m^3; the transport stage's time scale; the mass balance.
"""

from __future__ import annotations

import numpy as np

from verification.paper_scenes.schema import Param, SceneFileError, register_kind

PAPER = {"volume_change_transport": 0.016, "volume_change_growth": 0.068,
         "volume_change_total": 0.084, "collagen_range_kg_m3": [585.0, 626.0],
         "transport_stage_end_s": 25.0, "source": "section swelling, figures volume_evolution, "
         "after_growth"}

SPEC = {
    "model": {
        "flux_driver": Param("str", "-", choices=("LB-a", "LB-c"),
                             help="LB-a: p = tr(sigma^c)/3 (equalpr); LB-c: p = h(J^*) of (Pf)"),
        "growth": Param("str", "-", choices=("collagen-only", "product"),
                        help="F^g = F^gc, or F^gc F^gf (saturation)"),
        "bath": Param("str", "-", choices=("current", "reference")),
        "storage": Param("str", "-", choices=("consistent", "lumped"),
                         help="fluid and collagen storage and reaction sources: consistent "
                              "mass at the quadrature points, or row-sum lumped at the nodes"),
        "cavitation": Param("bool", "-"),
        "kappa_f": Param("float", "Pa", exclusive_minimum=0.0),
        "D_f": Param("float", "s", exclusive_minimum=0.0),
        "k_f": Param("float", "1/s", minimum=0.0),
        "rho0_c_ini": Param("float", "kg/m^3", exclusive_minimum=0.0),
        "rho0_f_ini": Param("float", "kg/m^3", exclusive_minimum=0.0,
                            help="initial = saturation concentration"),
        "rho_bath": Param("float", "kg/m^3", exclusive_minimum=0.0),
        "bathed_faces": Param("list[str]", "-", choices=("top", "lateral")),
    },
    "geometry": {
        "height": Param("float", "m", exclusive_minimum=0.0),
        "area": Param("float", "m^2", exclusive_minimum=0.0),
    },
    "mesh": {
        "n_r": Param("int", "1", minimum=1),
        "n_z": Param("int", "1", minimum=1),
        "order": Param("int", "1", choices=(1, 2)),
        "grading_r": Param("float", "1", minimum=1.0,
                           help="largest / smallest radial element, smallest at R0"),
        "grading_z": Param("float", "1", minimum=1.0,
                           help="largest / smallest axial element, smallest at the top"),
    },
    "time": {
        "t_end": Param("float", "s", exclusive_minimum=0.0),
        "dt": Param("float", "s", exclusive_minimum=0.0, help="up to t_switch"),
        "t_switch": Param("float", "s", exclusive_minimum=0.0),
        "dt_late": Param("float", "s", exclusive_minimum=0.0, help="after t_switch"),
        "output_times": Param("list[float]", "s", minimum=0.0),
        "figure_time": Param("float", "s", exclusive_minimum=0.0),
        "scheme": Param("str", "-", choices=("be",)),
    },
    "solver": {
        "method": Param("str", "-", choices=("monolithic", "staggered")),
        "rtol": Param("float", "1", exclusive_minimum=0.0),
        "max_passes": Param("int", "1", minimum=1),
        "linear_solver": Param("str", "-", choices=("superlu", "banded", "pardiso")),
    },
}


def time_grid(t_end: float, dt: float, t_switch: float, dt_late: float) -> np.ndarray:
    """0, dt, ..., t_switch, t_switch + dt_late, ..., t_end (one stage if t_end <= t_switch)."""
    t1 = min(t_switch, t_end)
    early = np.linspace(0.0, t1, int(round(t1 / dt)) + 1)
    if t_end <= t_switch * (1 + 1e-12):
        return early
    late = np.linspace(t1, t_end, int(round((t_end - t1) / dt_late)) + 1)
    return np.concatenate([early, late[1:]])


def _whole(n: float) -> bool:
    return abs(n - round(n)) <= 1e-9 * max(n, 1.0) and round(n) >= 1


def _check(scene) -> None:
    f = scene.path
    m, t = scene.values("model"), scene.values("time")
    if not m["bathed_faces"]:
        raise SceneFileError(f"{f}: model.bathed_faces: expected at least one of "
                             f"['top', 'lateral']")
    t1 = min(t["t_switch"], t["t_end"])
    if not _whole(t1 / t["dt"]):
        raise SceneFileError(f"{f}: time.t_switch / time.dt = {t1 / t['dt']:.6g} must be a "
                             f"whole number of steps (min(t_switch, t_end) = {t1} s)")
    if t["t_end"] > t["t_switch"] and not _whole((t["t_end"] - t["t_switch"]) / t["dt_late"]):
        raise SceneFileError(f"{f}: (time.t_end - time.t_switch) / time.dt_late = "
                             f"{(t['t_end'] - t['t_switch']) / t['dt_late']:.6g} must be a "
                             f"whole number of steps")
    grid = time_grid(t["t_end"], t["dt"], t["t_switch"], t["dt_late"])
    for key in ("output_times", "figure_time"):
        for v in np.atleast_1d(t[key]):
            if np.min(np.abs(grid - v)) > 1e-9 * t["t_end"]:
                raise SceneFileError(f"{f}: time.{key} = {v} s is not a step time (dt "
                                     f"{t['dt']} s to {t['t_switch']} s, then "
                                     f"{t['dt_late']} s to {t['t_end']} s)")
    if scene.value("solver", "linear_solver") == "pardiso":
        from reference.fem.linsolve import pardiso_available
        if not pardiso_available():
            raise SceneFileError(f"{f}: solver.linear_solver = 'pardiso' but pypardiso is not "
                                 f"installed (pip install growthref[pardiso])")


def graded(n: int, length: float, ratio: float) -> np.ndarray:
    """n + 1 coordinates on [0, length], element sizes in geometric progression, the
    smallest at ``length`` and ``ratio`` = largest / smallest (1: uniform)."""
    if n == 1 or ratio == 1.0:
        return np.linspace(0.0, length, n + 1)
    q = ratio ** (1.0 / (n - 1))
    h = q ** np.arange(n)[::-1]
    x = np.concatenate([[0.0], np.cumsum(h)])
    return x * (length / x[-1])


def swelling_problem(scene):
    """The coupled problem of the module docstring for a resolved scene."""
    import skfem

    from reference.coupling.problem import Constraint, CoupledProblem
    from reference.coupling.species import FirstOrderFluid
    from reference.fluid import fluid_mean_stress
    from reference.mechanics import TissueModel, WLCCollagen

    m, g, mesh = (scene.values(k) for k in ("model", "geometry", "mesh"))
    H = g["height"]
    R0 = float(np.sqrt(g["area"] / np.pi))
    r = graded(mesh["n_r"], R0, mesh["grading_r"])
    z = H / 2 + graded(mesh["n_z"], H / 2, mesh["grading_z"])
    quad = skfem.MeshQuad.init_tensor(r, z)
    model = TissueModel(WLCCollagen(), fluid="lower", kappa_f=m["kappa_f"],
                        cavitation=m["cavitation"],
                        lower_flux={"LB-a": "mean-stress", "LB-c": "fluid"}[m["flux_driver"]],
                        lower_growth={"collagen-only": "collagen",
                                      "product": "product"}[m["growth"]])
    tol = 1e-9 * H
    where = {"top": lambda X: np.abs(X[1] - H) < tol,
             "lateral": lambda X: np.abs(X[0] - R0) < tol}
    cons = [Constraint("u", lambda X: X[0] < tol, 0.0, 0),
            Constraint("u", lambda X: np.abs(X[1] - H / 2) < tol, 0.0, 1)]
    sat, bath = m["rho0_f_ini"], m["rho_bath"]
    for face in m["bathed_faces"]:
        if m["bath"] == "reference":
            cons.append(Constraint("rho0_f", where[face], bath))
        elif m["flux_driver"] == "LB-c":     # the fluid's own stress at the bath's value
            p_bath = float(fluid_mean_stress(np.asarray(sat / bath), kappa_f=m["kappa_f"],
                                             cavitation=m["cavitation"]))
            cons.append(Constraint("p", where[face], p_bath))
        else:                                # rho0^f_a = J_a rho_bath (R60's pull-back)
            cons.append(Constraint("rho0_f", where[face], bath, current=True))
    return CoupledProblem(
        mesh=quad, geometry="axisymmetric", order=mesh["order"], model=model, D_f=m["D_f"],
        fields={"rho0_c": m["rho0_c_ini"], "rho0_c_ini": m["rho0_c_ini"], "rho0_f_sat": sat},
        constraints=cons, collagen=True, storage=m["storage"],
        reactions=(FirstOrderFluid(k_f=m["k_f"], rho0_f_ini=m["rho0_f_ini"]),))


class SwellingKind:
    """Build, observe and report a swelling scene (module docstring)."""

    FULL = 4.0 * np.pi
    """Quarter meridian per radian -> full tendon: 2 pi radians, two halves."""

    REFINE = {"n_r": "count", "n_z": "count"}
    """The mesh parameters a refinement study varies (``bands``; the gradings are kept, so
    the smallest elements at the bathed faces halve with the counts)."""

    def __init__(self, scene):
        self.scene = scene
        self.m = scene.values("model")
        g = scene.values("geometry")
        self.height = g["height"]
        self.radius = float(np.sqrt(g["area"] / np.pi))
        self.problem = pb = swelling_problem(scene)
        X = pb.asm.basis.doflocs
        tol = 1e-9 * self.height
        mid = np.flatnonzero(np.abs(X[1] - self.height / 2) < tol)
        self.axis_mid = int(mid[np.argmin(X[0, mid])])
        self.rim_mid = int(mid[np.argmax(X[0, mid])])
        top = np.flatnonzero(np.abs(X[1] - self.height) < tol)
        self.top = top[np.argsort(X[0, top])]
        lat = np.flatnonzero(np.abs(X[0] - self.radius) < tol)
        self.lateral = lat[np.argsort(X[1, lat])]
        self.V0 = self.FULL * float(pb.asm.w.sum())
        s = scene.values("solver")
        self.solver = s["method"]
        self.options = {"linear_solver": s["linear_solver"], "rtol": s["rtol"]}
        if s["method"] != "monolithic":
            self.options["max_passes"] = s["max_passes"]
        t = scene.values("time")
        self._grid = time_grid(t["t_end"], t["dt"], t["t_switch"], t["dt_late"])

    # -------------------------------------------------------------- the run
    def initial_state(self) -> np.ndarray:
        return self.problem.initial_state(rho0_f=self.m["rho0_f_ini"],
                                          rho0_c=self.m["rho0_c_ini"])

    def times(self) -> np.ndarray:
        return self._grid

    def mesh_record(self) -> dict:
        mm = self.scene.values("mesh")
        return {"kind": "axisymmetric quarter meridian [0, R0] x [H/2, H], quadrilaterals "
                        "graded toward R0 and H", **mm,
                "n_elements": int(self.problem.mesh.t.shape[1]),
                "unknowns": int(self.problem.layout.size), "R0_m": self.radius,
                "H_m": self.height,
                "smallest_element_m": [float(np.min(np.diff(np.unique(self.problem.mesh.p[k]))))
                                       for k in (0, 1)]}

    def volume(self, x) -> float:
        """V = int J dV_0 over the full tendon, m^3 (J = det F: the deformed mesh's
        volume)."""
        a = self.problem.asm
        J = np.linalg.det(a.deformation_gradient(self.problem.layout.split(x)["u"]))
        return self.FULL * float(np.einsum("eq,eq->", a.w, J))

    def sink_rate(self, x) -> float:
        """int -Pi^f dV = int k^f (rho0^f - rho0^f_ini) dV over the full tendon, kg/s."""
        pb, a = self.problem, self.problem.asm
        rho = np.einsum("eqa,ea->eq", a.N, pb.layout.split(x)["rho0_f"][pb.sdofs])
        return self.FULL * self.m["k_f"] * float(np.einsum("eq,eq->", a.w,
                                                           rho - self.m["rho0_f_ini"]))

    def observe(self, x: np.ndarray, t: float, ctx, rec) -> dict:
        """The history scalars at a converged state (SI units, full tendon)."""
        pb = self.problem
        parts = pb.layout.split(x)
        masses = pb.total_masses(x)
        V = self.volume(x)
        Jn = pb.nodal_dilatation(x)
        u = parts["u"]
        R = pb.asm.basis.doflocs[0, self.top]
        uz_top = u[2 * self.top + 1]
        out = {"t": t, "volume": V, "volume_change": V / self.V0 - 1.0,
               "fluid_mass": self.FULL * masses["f"], "collagen_mass": self.FULL * masses["c"],
               "mean_rho0_f": masses["f"] / float(pb.asm.w.sum()),
               "mean_rho_f": self.FULL * masses["f"] / V,
               "rho0_f_axis": float(parts["rho0_f"][self.axis_mid]),
               "rho0_f_rim": float(parts["rho0_f"][self.rim_mid]),
               "rho_f_rim": float(parts["rho0_f"][self.rim_mid] / Jn[self.rim_mid]),
               "p_axis": float(parts["p"][self.axis_mid]),
               "p_rim": float(parts["p"][self.rim_mid]),
               "rho0_c_axis": float(parts["rho0_c"][self.axis_mid]),
               "rho0_c_rim": float(parts["rho0_c"][self.rim_mid]),
               "rho0_c_min": float(parts["rho0_c"].min()),
               "rho0_c_max": float(parts["rho0_c"].max()),
               "top_uz_mean": float(np.trapezoid(uz_top * R, R) / np.trapezoid(R, R)),
               "rim_ur_mid": float(u[2 * self.rim_mid])}
        if ctx is None:
            out.update(bath_inflow=0.0, sink_consumed=0.0, sub_step_fraction=1.0)
        else:
            # BE: this step's inflow and consumption at the new state over its last sub-step
            out["bath_inflow"] = -ctx.dt * self.FULL * float(np.sum(pb.fluid_outflow(x, ctx)))
            out["sink_consumed"] = ctx.dt * self.sink_rate(x)
            i = int(np.argmin(np.abs(self._grid - t)))
            out["sub_step_fraction"] = ctx.dt / float(self._grid[i] - self._grid[i - 1])
        out["iterations"] = 0 if rec is None else int(rec.iterations)
        return out

    # ------------------------------------------------------------ fields
    def fields(self, x: np.ndarray) -> tuple[np.ndarray, list, dict, dict]:
        """(points, cells, point_data, cell_data) for VTU: nodal u, rho0^f, p, rho0^c and
        rho^f = rho0^f / J_a; element means of J and of the reference flux M^f. Points are
        (R, Z, 0), SI units."""
        pb, a = self.problem, self.problem.asm
        parts = pb.layout.split(x)
        nv = pb.mesh.p.shape[1]
        pts = np.zeros((nv, 3))
        pts[:, :2] = pb.mesh.p.T
        u = np.zeros((nv, 3))
        u[:, :2] = parts["u"].reshape(-1, 2)[:nv]
        J = np.linalg.det(a.deformation_gradient(parts["u"]))
        M = pb.flux(x)
        w = a.w / a.w.sum(axis=1, keepdims=True)
        Jn = pb.nodal_dilatation(x)
        point = {"displacement": u, "rho0_f": parts["rho0_f"][:nv], "p": parts["p"][:nv],
                 "rho0_c": parts["rho0_c"][:nv], "rho_f": (parts["rho0_f"] / Jn)[:nv]}
        flux = np.einsum("eq,eqd->ed", w, M)
        cell = {"J": np.einsum("eq,eq->e", w, J),
                "flux_reference": np.concatenate([flux, np.zeros((flux.shape[0], 1))], axis=1)}
        cells = [("quad", pb.mesh.t[:4].T.astype(np.int64))]
        return pts, cells, point, {k: [v] for k, v in cell.items()}

    UNITS = {"displacement": "m", "rho0_f": "kg/m^3", "p": "Pa", "rho0_c": "kg/m^3",
             "rho_f": "kg/m^3 (per current volume)", "J": "1",
             "flux_reference": "kg/m^2/s (per reference area)"}

    # ------------------------------------------------------------ report
    def headline(self, fields_at: dict, history: dict) -> dict:
        """The paper's four numbers next to ours, and what explains them."""
        h = {k: np.asarray(v, dtype=float) for k, v in history.items()}
        t, V = h["t"], h["volume"]
        tc = self.scene.value("time", "t_switch")
        i_sw = int(np.argmin(np.abs(t - tc)))
        V0 = self.V0
        out: dict = {"readings": {k: self.m[k] for k in ("flux_driver", "growth", "bath",
                                                          "cavitation")},
                     "paper": PAPER, "V0_m3": V0, "t_switch_s": float(t[i_sw]),
                     "t_end_s": float(t[-1]),
                     "volume_change_transport": float(V[i_sw] / V0 - 1.0),
                     "volume_change_growth": float((V[-1] - V[i_sw]) / V0),
                     "volume_change_total": float(V[-1] / V0 - 1.0)}
        # the linear stretches: axial from the top face, radial at the mid-plane rim
        out["axial_stretch_minus_1"] = float(h["top_uz_mean"][-1] / (self.height / 2))
        out["radial_stretch_minus_1"] = float(h["rim_ur_mid"][-1] / self.radius)
        # the fluid at the end of the transport stage, and its time scale
        exc = h["mean_rho0_f"] - self.m["rho0_f_ini"]
        top_exc = float(np.max(exc[: i_sw + 1]))
        out["fluid_at_t_switch"] = {"mean_rho0_f": float(h["mean_rho0_f"][i_sw]),
                                    "mean_rho_f": float(h["mean_rho_f"][i_sw]),
                                    "rho0_f_axis": float(h["rho0_f_axis"][i_sw]),
                                    "rho0_f_rim": float(h["rho0_f_rim"][i_sw])}
        out["transport_time_scale_s"] = {
            f"{int(100 * q)}%": (float(t[np.argmax(exc >= q * top_exc)]) if top_exc > 0 else None)
            for q in (0.63, 0.9)}
        out["transport_time_scale_s"]["max_mean_excess_kg_m3"] = top_exc
        # collagen at the end (nodes) and where
        t_end = float(t[-1])
        if t_end in fields_at:
            pts, _, point, _ = fields_at[t_end]
            c = np.asarray(point["rho0_c"])
            i, j = int(np.argmax(c)), int(np.argmin(c))
            out["collagen_end"] = {"max": float(c[i]), "where_max_m": pts[i, :2].tolist(),
                                   "min": float(c[j]), "where_min_m": pts[j, :2].tolist(),
                                   "unit": "kg/m^3", "time_s": t_end}
        # mass: collagen gained = fluid consumed; fluid gained + consumed = bath inflow
        d_c = float(h["collagen_mass"][-1] - h["collagen_mass"][0])
        d_f = float(h["fluid_mass"][-1] - h["fluid_mass"][0])
        consumed, inflow = float(np.sum(h["sink_consumed"])), float(np.sum(h["bath_inflow"]))
        exact = bool(np.all(np.abs(h["sub_step_fraction"] - 1.0) < 1e-12))
        out["mass_balance_kg"] = {
            "collagen_gained": d_c, "fluid_gained": d_f, "sink_consumed": consumed,
            "bath_inflow": inflow,
            "collagen_minus_consumed_rel": (d_c - consumed) / max(abs(d_c), 1e-300),
            "total_minus_inflow_rel": (d_c + d_f - inflow) / max(abs(inflow), 1e-300),
            "steps_without_cuts": exact}
        it = h["iterations"][1:]
        out["iterations_per_step"] = ({"median": float(np.median(it)), "max": int(np.max(it))}
                                      if it.size else {})
        return out

    def figures(self, out_dir, fields_at: dict, history: dict, caption: str) -> list[str]:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        from verification.convergence import save_figure_atomic

        written = []
        t_fig = self.scene.value("time", "figure_time")
        for label in self.scene.meta.get("figures", []):
            fig, ax = plt.subplots(figsize=(6.4, 4.8))
            if label == "volume_evolution":
                t, V = np.asarray(history["t"]), np.asarray(history["volume"])
                ax.plot(t, 1e9 * V, label="computed")
                V0 = 1e9 * self.V0
                pt = [(0.0, V0), (25.0, V0 * 1.016), (1800.0, V0 * 1.084)]
                ax.plot(*zip(*pt), "o", mfc="none", label="paper: +1.6 % at 25 s, 8.4 % at 1800 s")
                ax.set_xlabel("t (s)")
                ax.set_ylabel("volume of the tendon (mm^3)")
                ax.legend()
            elif label in ("before_growth", "after_growth"):
                tt = 0.0 if label == "before_growth" else t_fig
                if tt not in fields_at:
                    plt.close(fig)
                    continue
                import matplotlib.tri as mtri
                pts, cells, point, _ = fields_at[tt]
                q = cells[0][1]
                tri = mtri.Triangulation(1e3 * pts[:, 0], 1e3 * pts[:, 1],
                                         np.vstack([q[:, [0, 1, 2]], q[:, [0, 2, 3]]]))
                c = ax.tripcolor(tri, point["rho0_c"], shading="gouraud", cmap="viridis")
                fig.colorbar(c, ax=ax, label=f"rho0^c (kg/m^3) at t = {tt:g} s")
                ax.set_xlabel("R (mm)")
                ax.set_ylabel("Z (mm)")
            else:
                plt.close(fig)
                continue
            ax.set_title(f"{label}: {self.scene.name}", fontsize=10)
            fig.text(0.01, 0.01, caption, fontsize=6, wrap=True)
            fig.tight_layout(rect=(0, 0.05, 1, 1))
            path = str(out_dir / f"{label}.png")
            save_figure_atomic(fig, path)
            plt.close(fig)
            written.append(path)
        return written


register_kind("swelling", SPEC, SwellingKind, _check)
