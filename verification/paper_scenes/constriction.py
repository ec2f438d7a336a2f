"""Scene kind ``constriction``: the immersed tendon under a radial constriction (section
``pinching``; scenes S2 upper bound, S3 lower bound, S5 reference bath).

The problem is :func:`verification.constriction.constriction_problem` (axisymmetric upper
half, mid-plane symmetry): u_r(R0, Z, t) = -lambda(t) eps(Z) R0, eps = max_strain
(1 - |2Z/H - 1|), lambda = min(t / ramp_time, 1), held after the ramp; the bath on the
bathed faces. What the run records, per step (``history``): the top face's axial
displacement at its centre, rim and area mean (half model: relative to the mid-plane; the
full tendon's top-to-bottom change is twice it), the fluid mass, the bath outflow, the
largest change of the current fluid concentration rho^f = rho0^f / J. Per output time: the
fields (VTU). Headline quantities (``summary.json``): at the figure time (1 s) the vertical
reference flux M^f . E_Z and the current one m^f . e_z (largest, smallest and where; which
one the paper's figures show is not printed: note N7 of docs/paper-vs-ours.md), rho0^f
(largest, smallest and where), and the relaxation of the top face after the ramp (figure
``topdisp``).
"""

from __future__ import annotations

import numpy as np

from verification.paper_scenes.schema import Param, SceneFileError, register_kind

SPEC = {
    "model": {
        "coupling": Param("str", "-", choices=("upper", "lower"),
                          help="upper: (Pf) strain homogenisation; lower: (equalpr)"),
        "cavitation": Param("bool", "-"),
        "kappa_f": Param("float", "Pa", exclusive_minimum=0.0),
        "D_f": Param("float", "s", exclusive_minimum=0.0),
        "rho0_c": Param("float", "kg/m^3", exclusive_minimum=0.0),
        "rho0_f": Param("float", "kg/m^3", exclusive_minimum=0.0,
                        help="initial = saturation = bath concentration"),
        "bath": Param("str", "-", choices=("current", "reference")),
        "bathed_faces": Param("list[str]", "-", choices=("top", "lateral")),
    },
    "geometry": {
        "height": Param("float", "m", exclusive_minimum=0.0),
        "area": Param("float", "m^2", exclusive_minimum=0.0),
    },
    "load": {
        "max_radial_strain": Param("float", "1", minimum=0.0),
        "ramp_time": Param("float", "s", exclusive_minimum=0.0),
    },
    "mesh": {
        "n_r": Param("int", "1", minimum=1),
        "n_z": Param("int", "1", minimum=1),
        "order": Param("int", "1", choices=(1, 2)),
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
        "linear_solver": Param("str", "-", choices=("superlu", "banded", "pardiso", "amg")),
    },
}


def _check(scene) -> None:
    f = scene.path
    m = scene.values("model")
    if m["bath"] == "current" and m["coupling"] == "lower":
        raise SceneFileError(f"{f}: model.bath: 'current' needs model.coupling = 'upper' (the "
                             f"lower bound's fluid stress is the mechanics', (equalpr); its "
                             f"bath is rho0_f on the reference boundary: 'reference', R60)")
    if not m["bathed_faces"]:
        raise SceneFileError(f"{f}: model.bathed_faces: expected at least one of "
                             f"['top', 'lateral']")
    t = scene.values("time")
    if t["dt"] > t["t_end"]:
        raise SceneFileError(f"{f}: time.dt = {t['dt']} s exceeds time.t_end = {t['t_end']} s")
    n = t["t_end"] / t["dt"]
    if abs(n - round(n)) > 1e-9 * n:
        raise SceneFileError(f"{f}: time.t_end / time.dt = {n:.6g} must be a whole number of "
                             f"steps")
    steps = dt_grid(scene)
    for key in ("output_times", "figure_time"):
        for v in np.atleast_1d(t[key]):
            if v > t["t_end"] * (1 + 1e-12) or np.min(np.abs(steps - v)) > 1e-9 * t["t_end"]:
                raise SceneFileError(f"{f}: time.{key} = {v} s is not a step time (steps of "
                                     f"{t['dt']} s to {t['t_end']} s)")
    if scene.value("solver", "linear_solver") == "pardiso":
        from reference.fem.linsolve import pardiso_available
        if not pardiso_available():
            raise SceneFileError(f"{f}: solver.linear_solver = 'pardiso' but pypardiso is not "
                                 f"installed (pip install growthref[pardiso])")


def dt_grid(scene) -> np.ndarray:
    t_end, dt = scene.value("time", "t_end"), scene.value("time", "dt")
    n = int(round(t_end / dt))
    return np.linspace(0.0, t_end, n + 1)


class ConstrictionKind:
    """Build, observe and report a constriction scene (module docstring)."""

    REFINE = {"n_r": "count", "n_z": "count"}
    """The mesh parameters a refinement study varies (``bands``)."""

    figures_known = ("topdisp", "eg2flux", "eg2conc", "lowerbound")

    def __init__(self, scene):
        from verification.constriction import constriction_problem

        self.scene = scene
        m, g, ld, mesh = (scene.values(k) for k in ("model", "geometry", "load", "mesh"))
        self.height = g["height"]
        self.radius = float(np.sqrt(g["area"] / np.pi))
        self.rho = m["rho0_f"]
        if m["rho0_c"] != m["rho0_f"]:
            # constriction_problem uses one concentration for collagen, fluid and bath
            raise SceneFileError(f"{scene.path}: model.rho0_c = {m['rho0_c']} must equal "
                                 f"model.rho0_f = {m['rho0_f']} for this kind (section "
                                 f"pinching: both 500 kg/m^3)")
        self.problem = constriction_problem(
            fluid=m["coupling"], n_r=mesh["n_r"], n_z=mesh["n_z"], order=mesh["order"],
            kappa_f=m["kappa_f"], D_f=m["D_f"], height=self.height, radius=self.radius,
            max_strain=ld["max_radial_strain"], ramp_time=ld["ramp_time"], rho=self.rho,
            bath=m["bath"], faces=tuple(m["bathed_faces"]), cavitation=m["cavitation"])
        pb = self.problem
        X = pb.asm.basis.doflocs
        tol = 1e-9 * self.height
        top = np.flatnonzero(np.abs(X[1] - self.height) < tol)
        self.top = top[np.argsort(X[0, top])]
        self.top_R = X[0, self.top]
        s = scene.values("solver")
        self.solver = s["method"]
        self.options = {"linear_solver": s["linear_solver"], "rtol": s["rtol"]}
        if s["method"] != "monolithic":
            self.options["max_passes"] = s["max_passes"]

    # -------------------------------------------------------------- the run
    def initial_state(self) -> np.ndarray:
        return self.problem.initial_state(rho0_f=self.rho)

    def times(self) -> np.ndarray:
        return dt_grid(self.scene)

    def mesh_record(self) -> dict:
        mm = self.scene.values("mesh")
        return {"kind": "axisymmetric upper half [0, R0] x [H/2, H], quadrilaterals",
                "n_r": mm["n_r"], "n_z": mm["n_z"], "order": mm["order"],
                "n_elements": int(self.problem.mesh.t.shape[1]),
                "unknowns": int(self.problem.layout.size), "R0_m": self.radius,
                "H_m": self.height}

    def observe(self, x: np.ndarray, t: float, ctx, rec) -> dict:
        """The history scalars at a converged state (SI units)."""
        pb = self.problem
        parts = pb.layout.split(x)
        uz = parts["u"][2 * self.top + 1]
        R = self.top_R
        area = np.trapezoid(R, R)
        out = {"t": t, "load_factor": min(t / self.scene.value("load", "ramp_time"), 1.0),
               "top_uz_centre": float(uz[0]), "top_uz_rim": float(uz[-1]),
               "top_uz_mean": float(np.trapezoid(uz * R, R) / area),
               "fluid_mass": pb.total_fluid_mass(x),
               "rho_f_max_rel_change": self.rho_f_change(x)}
        out["bath_outflow"] = self.outflow(x, ctx)
        out["iterations"] = 0 if rec is None else int(rec.iterations)
        return out

    def outflow(self, x, ctx) -> float:
        """The fluid leaving through the bathed faces, kg/s per radian (outward positive):
        the reaction of the fluid balance's replaced rows, i.e. minus its unreplaced
        residual there -- at the bath dofs of a current bath (``bath_outflow``), at the
        rho0^f-constrained dofs of a reference bath."""
        pb = self.problem
        if ctx is None:
            return 0.0
        if len(pb.bath):
            return float(np.sum(pb.bath_outflow(x, ctx)))
        raw = pb._assembled(x, ctx, ("rho0_f",))["rho0_f"]
        return float(-np.sum(raw[pb.constrained["rho0_f"]]))

    def rho_f_change(self, x) -> float:
        """max |rho^f - rho| / rho over the quadrature points, rho^f = rho0^f / J (the
        paper: "The current concentrations do not change for this boundary value
        problem")."""
        theta, rho_q = self._dilatation_and_content(x)
        return float(np.max(np.abs(rho_q / theta - self.rho)) / self.rho)

    def _dilatation_and_content(self, x):
        """(theta, rho0^f) at the quadrature points: the projected dilatation (F-bar; the
        fluid law reads J^* = theta rho0_sat / rho0^f, so rho^f = rho0^f / theta is the
        current concentration the model sees) and the reference fluid content."""
        a, pb = self.problem.asm, self.problem
        parts = pb.layout.split(x)
        _, _, theta, _, _ = pb._kinematics(parts["u"], slice(None))
        rho_q = np.einsum("eqa,ea->eq", a.N, parts["rho0_f"][pb.sdofs])
        return theta, rho_q

    # ------------------------------------------------------------ fields
    def fields(self, x: np.ndarray) -> tuple[np.ndarray, list, dict, dict]:
        """(points (n, 3), cells, point_data, cell_data) of the state, for VTU: nodal u,
        rho0^f, p; element means of J, the projected dilatation theta, rho^f = rho0^f /
        theta, the reference flux M^f and the current
        m^f = F M^f / J. Points are (R, Z, 0) (the meridian), SI units."""
        pb, a = self.problem, self.problem.asm
        parts = pb.layout.split(x)
        nv = pb.mesh.p.shape[1]                        # the vertices (Q2: first dofs)
        pts = np.zeros((nv, 3))
        pts[:, :2] = pb.mesh.p.T
        u = np.zeros((nv, 3))
        u[:, :2] = parts["u"].reshape(-1, 2)[:nv]
        F = a.deformation_gradient(parts["u"])
        J = np.linalg.det(F)
        M = pb.flux(x)                                 # (e, q, 2) reference
        M3 = np.concatenate([M, np.zeros(M.shape[:2] + (1,))], axis=-1)
        m = np.einsum("eqij,eqj->eqi", F[..., :3, :3], M3) / J[..., None]
        theta, rho_q = self._dilatation_and_content(x)
        w = a.w / a.w.sum(axis=1, keepdims=True)

        def mean(q):
            return np.einsum("eq,eq...->e...", w, q)
        flux_ref, flux_cur = mean(M3), mean(m)
        point = {"displacement": u, "rho0_f": parts["rho0_f"][:nv], "p": parts["p"][:nv]}
        cell = {"J": mean(J), "theta": mean(theta), "rho_f": mean(rho_q / theta), "flux_reference": flux_ref,
                "flux_current": flux_cur}
        cells = [("quad", pb.mesh.t[:4].T.astype(np.int64))]
        return pts, cells, point, {k: [v] for k, v in cell.items()}

    UNITS = {"displacement": "m", "rho0_f": "kg/m^3", "p": "Pa", "J": "1", "theta": "1",
             "rho_f": "kg/m^3", "flux_reference": "kg/m^2/s (per reference area)",
             "flux_current": "kg/m^2/s (per current area)"}

    # ------------------------------------------------------------ report
    def headline(self, fields_at: dict, history: dict) -> dict:
        """Headline quantities from the fields at the figure time and the history."""
        t_fig = self.scene.value("time", "figure_time")
        out: dict = {}
        if t_fig in fields_at:
            pts, cells, point, cell = fields_at[t_fig]
            centroids = pts[cells[0][1]].mean(axis=1)[:, :2]
            quads = pts[cells[0][1]][..., :2]                       # (e, 4, 2)
            x, y = quads[..., 0], quads[..., 1]
            area = 0.5 * np.abs(np.sum(x * np.roll(y, -1, 1) - np.roll(x, -1, 1) * y, 1))
            vol = area * centroids[:, 0]                            # per radian
            for key, name in (("flux_reference", "vertical_flux_reference"),
                              ("flux_current", "vertical_flux_current")):
                fz = cell[key][0][:, 1]
                out[name] = _extremes(fz, centroids, "kg/m^2/s")
                out[name]["positive_fraction"] = float(np.sum(vol * (fz > 0)) / np.sum(vol))
                out[name]["max_abs"] = float(np.max(np.abs(fz)))
                out[name]["volume_mean_abs"] = float(np.sum(vol * np.abs(fz)) / np.sum(vol))
            out["rho0_f"] = _extremes(point["rho0_f"], pts[:, :2], "kg/m^3")
            top = np.abs(pts[:, 1] - self.height) < 1e-9 * self.height
            # figure eg2conc: "higher near the top and bottom faces" (the half model's top
            # face stands for both): the top face's nodal mean against the nodal mean
            out["rho0_f"]["top_face_minus_mean"] = float(np.mean(point["rho0_f"][top])
                                                         - np.mean(point["rho0_f"]))
            out["time_s"] = t_fig
        t = np.asarray(history["t"])
        uz = np.asarray(history["top_uz_centre"])
        ramp = self.scene.value("load", "ramp_time")
        i_ramp = int(np.argmin(np.abs(t - ramp)))
        out["top_uz_centre_end_of_ramp_m"] = float(uz[i_ramp])
        out["top_uz_centre_end_m"] = float(uz[-1])
        out["relaxation_after_ramp_m"] = float(uz[i_ramp] - uz[-1])
        out["rho_f_max_rel_change"] = float(np.max(history["rho_f_max_rel_change"]))
        # the fluid that crossed the bathed faces, sum_n dt_n Q_n (BE), kg per radian of
        # the half model, outward positive
        q = np.asarray(history["bath_outflow"])
        out["bath_outflow_total_kg"] = float(np.sum(np.diff(t) * q[1:]))
        out["bath_outflow_end_kg_per_s"] = float(q[-1])
        out["iterations_per_step"] = {"median": float(np.median(history["iterations"][1:])),
                                      "max": int(np.max(history["iterations"][1:]))}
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
            if label == "topdisp":
                t = np.asarray(history["t"])
                for key, lab in (("top_uz_centre", "centre"), ("top_uz_rim", "rim"),
                                 ("top_uz_mean", "area mean")):
                    ax.plot(t, 1e3 * np.asarray(history[key]), label=lab)
                ax.set_xlabel("t (s)")
                ax.set_ylabel("top-face u_z (mm, relative to the mid-plane)")
                ax.legend(loc="center left")
                # the relaxation after the ramp is 1e-4 of the rise: its own axes (nm)
                ramp = self.scene.value("load", "ramp_time")
                hold = t >= ramp - 1e-12
                if np.count_nonzero(hold) > 1:
                    ins = ax.inset_axes([0.42, 0.12, 0.53, 0.45])
                    for key in ("top_uz_centre", "top_uz_rim", "top_uz_mean"):
                        uz = np.asarray(history[key])[hold]
                        ins.plot(t[hold], 1e9 * (uz - uz[0]))
                    ins.set_xlabel("t (s)", fontsize=7)
                    ins.set_ylabel(f"u_z - u_z({ramp:g} s) (nm)", fontsize=7)
                    ins.tick_params(labelsize=6)
                    ins.set_title("after the ramp", fontsize=7)
            elif label in ("eg2flux", "lowerbound", "eg2conc") and t_fig in fields_at:
                pts, cells, point, cell = fields_at[t_fig]
                quads = cells[0][1]
                import matplotlib.tri as mtri
                tri = mtri.Triangulation(1e3 * pts[:, 0], 1e3 * pts[:, 1],
                                         np.vstack([quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]]))
                if label == "eg2conc":
                    # the change from the initial 500 kg/m^3 is ~1e-2 of it: plotted as the
                    # change, so the colour bar needs no offset notation
                    ini = self.scene.value("model", "rho0_f")
                    c = ax.tripcolor(tri, np.asarray(point["rho0_f"]) - ini,
                                     shading="gouraud", cmap="viridis")
                    cb = fig.colorbar(c, ax=ax, label=f"rho0^f - {ini:g} kg/m^3 (kg/m^3)")
                    cb.formatter.set_useOffset(False)
                    cb.update_ticks()
                else:
                    fz = np.tile(cell["flux_reference"][0][:, 1], 2)
                    c = ax.tripcolor(tri, facecolors=fz, cmap="coolwarm")
                    fig.colorbar(c, ax=ax, label="M^f . E_Z (kg/m^2/s)")
                ax.set_xlabel("R (mm)")
                ax.set_ylabel("Z (mm)")
                ax.set_aspect("auto")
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


def _extremes(values: np.ndarray, where: np.ndarray, unit: str) -> dict:
    i, j = int(np.argmax(values)), int(np.argmin(values))
    return {"max": float(values[i]), "where_max_m": where[i].tolist(),
            "min": float(values[j]), "where_min_m": where[j].tolist(), "unit": unit}


register_kind("constriction", SPEC, ConstrictionKind, _check)
