"""Scene kind ``resnorms``: Table ``resnorms`` of the paper (scene S4; register R17).

One time step (dt of the constriction scenes, 0.1 s) of the constriction, for the strongly
coupled case (upper bound, scene ``constriction-upper``) and the weakly coupled one (lower
bound, ``constriction-lower``), solved with the paper's staggered split: a pass is one
mechanics solve at fixed reference concentrations (Newton; its rows are the mechanics
residual norms) followed by one transport solve at fixed displacement. The step's start is
reached by the scene's own solver (converged BE steps from rest); which step the paper's
"typical time increment" was is not printed, so the scene takes one inside the ramp and one
in the hold (``cases.step_starts``). Per case and step: the table in the printed layout
(pass, Newton row, |R_u|, cumulative wall time), ``q`` = the per-pass contraction of the
first residual of passes >= 2 (least squares, as for the printed data), Newton ratios
within the passes, passes to the tolerance, and the weak/strong time ratio; next to the
same figures of the printed table (``verification.resnorms``). Not comparable: absolute
residuals and seconds (units, norm, mesh, machine; register R17), and the pass 1 -> 2
ratio (the printed pass-1 first residual carries the load increment on the free dofs;
ours is the previous equilibrium's, the increment entering through the Dirichlet rows).
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from verification.paper_scenes.schema import Param, SceneFileError, register_kind

SPEC = {
    "cases": {
        "strong": Param("str", "-", help="the strongly coupled scene (a scene name)"),
        "weak": Param("str", "-", help="the weakly coupled scene"),
        "step_starts": Param("list[float]", "s", minimum=0.0),
    },
    "mesh": {
        "n_r": Param("int", "1", minimum=1),
        "n_z": Param("int", "1", minimum=1),
    },
    "solver": {
        "sweep": Param("str", "-", choices=("MT", "TM")),
        "table_passes": Param("int", "1", minimum=2),
        "max_passes": Param("int", "1", minimum=2),
        "rtol": Param("float", "1", exclusive_minimum=0.0),
    },
}


def _check(scene) -> None:
    from verification.paper_scenes import scene_files

    for key in ("strong", "weak"):
        name = scene.value("cases", key)
        if name not in scene_files():
            raise SceneFileError(f"{scene.path}: cases.{key}: expected a shipped scene name "
                                 f"({', '.join(scene_files())}), got {name!r}")


class ResnormsKind:
    """A one-step analysis: runs itself (``run``), no time series to checkpoint."""

    figures_known = ("resnorms",)

    def __init__(self, scene):
        self.scene = scene
        self.solver = "staggered"
        self.options = dict(scene.values("solver"))

    def mesh_record(self) -> dict:
        m = self.scene.values("mesh")
        return {"kind": "axisymmetric upper half (the constriction scenes' geometry)",
                "n_r": m["n_r"], "n_z": m["n_z"], "order": 1,
                "n_elements": m["n_r"] * m["n_z"]}

    def _case(self, name: str, t_start: float, progress) -> dict:
        from reference.coupling.march import march
        from reference.coupling.solvers import solve_step
        from reference.fem.field import StepContext
        from verification.paper_scenes import load_scene
        from verification.paper_scenes.constriction import ConstrictionKind

        m = self.scene.values("mesh")
        base = load_scene(name, overrides={"mesh.n_r": m["n_r"], "mesh.n_z": m["n_z"]})
        kind = ConstrictionKind(base)
        dt = base.value("time", "dt")
        n = int(round(t_start / dt))
        if abs(n * dt - t_start) > 1e-9 * max(t_start, dt):
            raise SceneFileError(f"{self.scene.path}: cases.step_starts: {t_start} s is not a "
                                 f"whole number of steps of {dt} s (scene {name})")
        x = kind.initial_state()
        if n:
            run = march(kind.problem, x, np.linspace(0.0, t_start, n + 1), solver=kind.solver,
                        scheme="be", **kind.options)
            x = run.states[-1]
        ctx = StepContext(t=t_start + dt, dt=dt, scheme="be", step=1, history=(x,))
        s = self.options
        out = {"scene": name, "coupling": base.value("model", "coupling"),
               "step": [t_start, t_start + dt]}
        for label, cap in (("table", s["table_passes"]), ("converged", s["max_passes"])):
            t0 = time.perf_counter()
            rec = solve_step("staggered", kind.problem, x.copy(), ctx, sweep=s["sweep"],
                             rtol=s["rtol"], max_passes=cap,
                             linear_solver=base.value("solver", "linear_solver"))
            wall = time.perf_counter() - t0
            first = np.asarray(rec.pass_start, dtype=float)
            rows = [{"pass": int(k), "residual": float(r), "cpu_s": float(w)}
                    for k, r, w in rec.rows]
            out[label] = {
                "passes": int(rec.iterations), "converged": bool(rec.converged),
                "wall_s": wall, "rows": rows, "first_residuals": first.tolist(),
                "contraction": _contraction(first),
                # not comparable with the printed ratio: the paper's pass-1 first residual
                # carries the load increment on the free dofs (2.138e-2), ours is the old
                # equilibrium's (the increment enters through the Dirichlet rows); kept as
                # data, left out of the comparison
                "pass1_to_2": float(first[1] / first[0]) if first.size > 1 and first[0] else None,
                "newton_per_pass": list(rec.newton_per_pass),
                "newton_ratios": _newton_ratios(rows)}
            if progress is not None:
                progress(f"{name} {t_start}->{t_start + dt} s: {label} {rec.iterations} passes")
        return out

    def run(self, out_dir: Path, progress=None) -> dict:
        from verification import resnorms as printed

        cases = {}
        for t_start in self.scene.value("cases", "step_starts"):
            for key in ("strong", "weak"):
                cases.setdefault(key, []).append(
                    self._case(self.scene.value("cases", key), float(t_start), progress))
        paper = printed.figures()
        comparison = []
        for i, t_start in enumerate(self.scene.value("cases", "step_starts")):
            s, w = cases["strong"][i]["table"], cases["weak"][i]["table"]
            comparison.append({
                "step_start_s": t_start,
                "contraction": {"strong": s["contraction"], "weak": w["contraction"],
                                "paper_strong": paper["strong"]["contraction"],
                                "paper_weak": paper["weak"]["contraction"]},
                "pass1_to_2": {"comparable": False,
                               "why": "the paper's pass-1 first residual carries the load "
                                      "increment on the free dofs; ours is the previous "
                                      "equilibrium's (the increment is in the Dirichlet rows)",
                               "paper_strong": paper["strong"]["pass1_to_2"],
                               "paper_weak": paper["weak"]["pass1_to_2"]},
                "passes_to_tolerance": {
                    "strong": cases["strong"][i]["converged"]["passes"],
                    "weak": cases["weak"][i]["converged"]["passes"]},
                "time_ratio_weak_over_strong": w["wall_s"] / s["wall_s"],
                "paper_time_ratio_weak_over_strong": 622.3 / 755.58})
        self._csv(out_dir / "resnorms.csv", cases)
        return {"cases": cases, "comparison": comparison,
                "paper": {k: paper[k] for k in ("strong", "weak")},
                "tables": "resnorms.csv"}

    @staticmethod
    def text(result: dict) -> list[str]:
        """A few lines for the command line."""
        lines = []
        for c in result["comparison"]:
            q = c["contraction"]

            def f(v, case):
                if v is None:               # fewer than two passes >= 2
                    n = c["passes_to_tolerance"][case]
                    return f"none (converged in {n} pass{'es' if n != 1 else ''})"
                return f"{v:.3g}"
            lines.append(
                f"step from {c['step_start_s']:g} s: contraction per pass strong {f(q['strong'], 'strong')}"
                f" (paper {q['paper_strong']:.3g}), weak {f(q['weak'], 'weak')} (paper "
                f"{q['paper_weak']:.3g}); passes to the tolerance strong "
                f"{c['passes_to_tolerance']['strong']}, weak {c['passes_to_tolerance']['weak']}"
                f" (weak/strong time {c['time_ratio_weak_over_strong']:.2f}, paper "
                f"{c['paper_time_ratio_weak_over_strong']:.2f})")
        return lines

    @staticmethod
    def _csv(path: Path, cases: dict) -> None:
        import csv

        from reference.atomic import atomic_path

        with atomic_path(str(path), suffix=".csv") as tmp, open(tmp, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["case", "scene", "step_start_s", "pass", "iteration", "residual",
                        "relative", "cpu_s"])
            for case, runs in cases.items():
                for r in runs:
                    rows = r["table"]["rows"]
                    r0 = rows[0]["residual"] if rows else 1.0
                    it = {}
                    for row in rows:
                        it[row["pass"]] = it.get(row["pass"], 0) + 1
                        w.writerow([case, r["scene"], repr(r["step"][0]), row["pass"],
                                    it[row["pass"]], repr(row["residual"]),
                                    repr(row["residual"] / r0 if r0 else float("nan")),
                                    repr(row["cpu_s"])])

    def figures(self, out_dir: Path, result: dict, caption: str) -> list[str]:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        from verification.convergence import save_figure_atomic

        if "resnorms" not in self.scene.meta.get("figures", []):
            return []
        fig, ax = plt.subplots(figsize=(6.4, 4.8))
        notes = []
        for key, style in (("strong", "-o"), ("weak", "-s")):
            p = np.asarray(result["paper"][key]["first_residuals"])
            ax.semilogy(np.arange(2, p.size + 1), p[1:] / p[1], "k" + style[1:] + "--",
                        mfc="none", label=f"paper, {key}")
            for r in result["cases"][key]:
                f = np.asarray(r["table"]["first_residuals"])
                if f.size < 2:
                    notes.append(f"ours, {key}, step from {r['step'][0]:g} s: converged in "
                                 f"{r['table']['passes']} pass")
                    continue
                ax.semilogy(np.arange(2, f.size + 1), f[1:] / f[1], style,
                            label=f"ours, {key}, step from {r['step'][0]:g} s")
        ax.set_xlabel("pass")
        ax.set_ylabel("first mechanics residual of the pass / pass 2")
        ax.legend(fontsize=7, title="\n".join(notes) or None, title_fontsize=6)
        ax.set_title(f"resnorms: {self.scene.name}", fontsize=10)
        fig.text(0.01, 0.01, caption, fontsize=6, wrap=True)
        fig.tight_layout(rect=(0, 0.05, 1, 1))
        path = str(out_dir / "resnorms.png")
        save_figure_atomic(fig, path)
        plt.close(fig)
        return [path]


def _contraction(first: np.ndarray) -> float | None:
    """Least-squares slope of log r over passes >= 2 (as ``verification.resnorms``); None
    with fewer than two such passes or a zero residual."""
    r = first[1:]
    if r.size < 2 or np.any(r <= 0):
        return None
    k = np.arange(r.size)
    return float(np.exp(np.polyfit(k, np.log(r), 1)[0]))


def _newton_ratios(rows: list[dict]) -> dict:
    by: dict[int, list[float]] = {}
    for row in rows:
        by.setdefault(row["pass"], []).append(row["residual"])
    return {str(k): [float(b / a) if a else None for a, b in zip(v, v[1:])]
            for k, v in by.items()}


register_kind("resnorms", SPEC, ResnormsKind, _check)
