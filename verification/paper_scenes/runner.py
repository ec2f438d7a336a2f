"""Run a scene: step it, checkpoint it, write everything a reader of the paper compares.

``run_scene(scene, out_dir, resume=False, progress=True)`` steps the scene's coupled
problem with backward Euler (``reference.coupling.march``, one step of the scene's grid
at a time, dt cut and retried inside a step when a solve fails) and writes into
``out_dir``:

- ``checkpoint.npz`` after every step: the state, the step index, the history so far, the
  per-step solver records, the scene's digest. Written whole or not at all
  (``reference.atomic``): a run killed at any moment, even during a write, is resumed with
  ``resume=True`` from the last complete checkpoint. A step depends only on the state
  before it (BE), the solvers are deterministic (SuperLU by default), so the resumed run's
  numbers are bit-identical to an uninterrupted one's (the test suite kills a run with
  SIGKILL, inside and outside a checkpoint write, and compares).
- ``fields_NNNN.vtu`` at every output time, and ``fields.pvd`` (the time series for
  ParaView), rewritten after each so a running or killed run can be opened;
- at the end: ``summary.json`` (provenance, the scene as resolved, the headline
  quantities, the per-step solver records, ``history``), ``history.csv`` and the figures
  the scene names (PNG, named by the paper's figure labels).

A step that fails after every dt cut stops the run with the culprit named
(:class:`SceneRunError`); ``failure.json`` then holds the message, the history and the
per-step records up to the last converged step, the checkpoint that state.

Nothing is downloaded; every file is written through :func:`reference.atomic.atomic_path`.
"""

from __future__ import annotations

import csv
import glob
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

from reference.atomic import PARTIAL_PREFIX, atomic_path
from verification.paper_scenes.schema import Scene, SceneFileError

CHECKPOINT = "checkpoint.npz"


class SceneRunError(RuntimeError):
    """A scene run that could not complete (a step failed after every dt cut); the
    message names the culprit."""


class SceneDirectoryError(SceneRunError):
    """An output directory that does not fit the request (raised before any step): a
    previous run there without ``resume``, nothing to resume, or a checkpoint of another
    scene or other parameters."""


def kind_for(scene: Scene):
    from verification.paper_scenes.schema import KINDS

    return KINDS[scene.kind](scene)


def _record(rec, dt: float, wall: float) -> dict:
    return {"dt_s": dt, "solver": rec.solver, "converged": bool(rec.converged),
            "iterations": int(rec.iterations), "residuals": [float(r) for r in rec.residuals],
            "newton_per_pass": list(rec.newton_per_pass), "wall_s": wall}


def _write_checkpoint(path: Path, **arrays) -> None:
    with atomic_path(str(path), suffix=".npz") as tmp:
        np.savez(tmp, **arrays)


def _remove_stale_partials(out_dir: Path) -> list[str]:
    """Temporary files of writes that a killed run left (``reference.atomic``'s prefix)."""
    stale = glob.glob(str(out_dir / f"{PARTIAL_PREFIX}*"))
    for p in stale:
        os.unlink(p)
    return stale


def _write_vtu(path: Path, fields, units: dict, t: float) -> None:
    import meshio

    pts, cells, point, cell = fields
    mesh = meshio.Mesh(pts, cells, point_data=point, cell_data=cell,
                       field_data={})
    with atomic_path(str(path), suffix=".vtu") as tmp:
        meshio.write(tmp, mesh, file_format="vtu", binary=True)


def _write_pvd(path: Path, entries: list[tuple[float, str]]) -> None:
    lines = ['<?xml version="1.0"?>',
             '<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">',
             "  <Collection>"]
    lines += [f'    <DataSet timestep="{t!r}" group="" part="0" file="{f}"/>'
              for t, f in entries]
    lines += ["  </Collection>", "</VTKFile>", ""]
    with atomic_path(str(path), suffix=".pvd") as tmp, open(tmp, "w") as fh:
        fh.write("\n".join(lines))


def _write_csv(path: Path, history: dict) -> None:
    keys = list(history)
    with atomic_path(str(path), suffix=".csv") as tmp, open(tmp, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(keys)
        for row in zip(*(history[k] for k in keys)):
            w.writerow([repr(float(v)) for v in row])


def _changed(scene) -> str:
    """The caption's note of the values changed with --set (the description is the file's:
    a run to another t_end must not be captioned with the file's time span)."""
    if not scene.overrides:
        return ""
    return "; changed: " + ", ".join(f"{k} = {v}" for k, v in sorted(scene.overrides.items()))


def run_scene(scene: Scene, out_dir: str | Path, *, resume: bool = False,
              progress: bool = True, stop_after: int | None = None) -> dict:
    """Run ``scene`` into ``out_dir`` (module docstring); returns the summary.
    ``stop_after``: stop (checkpointed, no summary) after that many steps in this call
    (tests of resuming)."""
    from reference.coupling.march import CoupledStepError, march
    from reference.fem.field import StepContext

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    kind = kind_for(scene)
    if hasattr(kind, "run"):
        return _run_analysis(scene, kind, out, resume=resume, progress=progress)
    times = kind.times()
    digest = scene.digest()
    ck = out / CHECKPOINT
    history: dict[str, list[float]] = {}
    records: list[dict] = []
    outputs: list[tuple[float, str]] = []
    output_times = [float(v) for v in scene.value("time", "output_times")]
    fig_time = float(scene.value("time", "figure_time"))
    keep_fields = sorted(set(output_times) | {fig_time})
    if resume:
        _remove_stale_partials(out)
        if not ck.exists():
            raise SceneDirectoryError(f"--resume {out}: no {CHECKPOINT} there (nothing to resume)")
        with np.load(ck, allow_pickle=False) as z:
            if str(z["digest"]) != digest:
                raise SceneDirectoryError(
                    f"--resume {out}: the checkpoint belongs to another scene or other "
                    f"parameters (digest {z['digest']} vs {digest}); rerun without --resume "
                    f"or with the same scene file, --quick and --set values")
            x = z["x"].copy()
            n0 = int(z["step"])
            state = json.loads(str(z["state"]))
        history, records, outputs = state["history"], state["records"], [
            tuple(e) for e in state["outputs"]]
    else:
        stale = [p for p in (ck, out / "summary.json") if p.exists()]
        if stale:
            raise SceneDirectoryError(f"{out} holds a previous run ({stale[0].name}); resume it with "
                                f"--resume {out}, or choose an empty --out directory")
        x = kind.initial_state()
        n0 = 0
        for k, v in kind.observe(x, float(times[0]), None, None).items():
            history[k] = [v]
        if float(times[0]) in keep_fields:
            outputs.append(_output(out, kind, x, float(times[0]), len(outputs), outputs))
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=times.size - 1, initial=n0, desc=scene.name, unit="step",
                   file=sys.stderr, leave=False)
    steps_here = 0
    for n in range(n0 + 1, times.size):
        t0 = time.perf_counter()
        try:
            run = march(kind.problem, x, times[n - 1:n + 1], solver=kind.solver,
                        scheme="be", **kind.options)
        except CoupledStepError as exc:
            if bar is not None:
                bar.close()
            msg = (f"scene {scene.name}: step {n} (t = {times[n]:.6g} s) failed: {exc}; the "
                   f"last converged state (t = {times[n - 1]:.6g} s) is in {ck}")
            _write_failure(out, scene, kind, msg, exc, float(times[n]), history, records)
            raise SceneRunError(msg + f"; the run so far in {out / FAILURE}") from exc
        wall = time.perf_counter() - t0
        x = run.states[-1]
        rec = run.records[-1]
        rec_d = _record(rec, float(times[n] - times[n - 1]), wall)
        rec_d["sub_steps"] = len(run.records)
        rec_d["cuts"] = run.cuts
        records.append(rec_d)
        ctx = StepContext(t=float(times[n]), dt=float(run.times[-1] - run.times[-2]),
                          scheme="be", step=1, history=(run.states[-2],))
        for k, v in kind.observe(x, float(times[n]), ctx, rec).items():
            history.setdefault(k, []).append(v)
        t_n = float(times[n])
        if any(abs(t_n - tk) <= 1e-9 * max(1.0, tk) for tk in keep_fields):
            outputs.append(_output(out, kind, x, t_n, len(outputs), outputs))
        state = {"history": history, "records": records, "outputs": outputs}
        _write_checkpoint(ck, x=x, step=n, digest=digest, state=json.dumps(state))
        if bar is not None:
            bar.update(1)
            bar.set_postfix(t=f"{t_n:.3g}s", it=rec.iterations)
        steps_here += 1
        if stop_after is not None and steps_here >= stop_after and n < times.size - 1:
            if bar is not None:
                bar.close()
            return {"stopped_at_step": n}
    if bar is not None:
        bar.close()
    return _finish(scene, kind, out, history, records, outputs, fig_time)


def _run_analysis(scene: Scene, kind, out: Path, *, resume: bool, progress: bool) -> dict:
    """A kind that runs itself (``kind.run(out, progress)``: a short analysis, not a time
    series, e.g. the one step of Table ``resnorms``): no checkpoint; its result becomes the
    summary's ``result``."""
    from verification.convergence import write_json_atomic
    from verification.provenance import provenance

    if resume:
        raise SceneDirectoryError(f"--resume {out}: scene {scene.name} is a one-step analysis "
                                  f"with nothing to resume; run it again into an empty "
                                  f"directory")
    if (out / "summary.json").exists():
        raise SceneDirectoryError(f"{out} holds a previous run (summary.json); choose an "
                                  f"empty --out directory")

    def say(msg):
        if progress:
            print(f"{scene.name}: {msg}", file=sys.stderr, flush=True)
    t0 = time.perf_counter()
    result = kind.run(out, progress=say)
    readings = scene.meta.get("readings")
    mr = kind.mesh_record()
    caption = (f"{scene.name}: {scene.meta['description']}. Mesh: {mr['n_elements']} elements;"
               f" solver {kind.solver}" + (f"; readings {', '.join(readings)}" if readings
                                            else "") + ("; quick form" if scene.quick else "")
               + _changed(scene))
    figures = kind.figures(out, result, caption)
    summary = {
        "schema": "growthref.scene-analysis/1",
        "provenance": provenance(scene=scene.name, quick=scene.quick,
                                 solver={"method": kind.solver, **_plain(kind.options)},
                                 mesh=mr, readings=readings),
        "scene": scene.as_dict(), "result": result, "text": kind.text(result),
        "wall_s": time.perf_counter() - t0,
        "outputs": {"figures": [Path(f).name for f in figures]}}
    write_json_atomic(str(out / "summary.json"), summary)
    return summary


FAILURE = "failure.json"


def _plain(options: dict) -> dict:
    """Solver options as JSON values (a callable, e.g. a linear solver object, by repr)."""
    return {k: v if isinstance(v, (str, int, float, bool, type(None))) else repr(v)
            for k, v in options.items()}


def _write_failure(out: Path, scene, kind, message: str, exc, t_failed: float,
                   history: dict, records: list) -> None:
    """What a failed run leaves besides its checkpoint: the culprit, the history and the
    per-step records up to the last converged step (``growthref.scene-failure/1``)."""
    from verification.convergence import write_json_atomic
    from verification.provenance import provenance

    write_json_atomic(str(out / FAILURE), {
        "schema": "growthref.scene-failure/1", "message": message,
        "failed_at_s": t_failed, "last_converged_s": history["t"][-1],
        "culprit": {"field": getattr(exc, "field", None),
                    "element": getattr(exc, "element", None),
                    "residuals": list(getattr(exc, "history", []) or [])},
        "scene": scene.as_dict(), "history": history, "steps": records,
        "provenance": provenance(scene=scene.name, quick=scene.quick,
                                 solver={"method": kind.solver, **_plain(kind.options)},
                                 mesh=kind.mesh_record())})


def _output(out: Path, kind, x, t: float, index: int, outputs: list) -> tuple[float, str]:
    name = f"fields_{index:04d}.vtu"
    _write_vtu(out / name, kind.fields(x), kind.UNITS, t)
    _write_pvd(out / "fields.pvd", [(tt, f) for tt, f in outputs] + [(t, name)])
    return (t, name)


def _read_fields(out: Path, name: str):
    import meshio

    m = meshio.read(out / name)
    cells = [(c.type, c.data) for c in m.cells]
    return m.points, cells, m.point_data, m.cell_data


def _finish(scene, kind, out, history, records, outputs, fig_time) -> dict:
    from verification.convergence import write_json_atomic
    from verification.provenance import provenance

    fields_at = {t: _read_fields(out, f) for t, f in outputs}
    headline = kind.headline(fields_at, history)
    readings = scene.meta.get("readings", None)
    mr = kind.mesh_record()
    t = scene.values("time")
    steps = (f"BE dt {t['dt']} s" + (f" to {t['t_switch']} s, then {t['dt_late']} s"
                                      if "dt_late" in t else ""))
    caption = (f"{scene.name}: {scene.meta['description']}. Mesh: {mr['n_elements']} elements,"
               f" Q{mr['order']}; {steps}; solver {kind.solver}"
               + (f"; readings {', '.join(readings)}" if readings else "")
               + ("; quick form" if scene.quick else "") + _changed(scene))
    figures = kind.figures(out, fields_at, history, caption)
    summary = {
        "schema": "growthref.scene/1",
        "provenance": provenance(scene=scene.name, quick=scene.quick,
                                 solver={"method": kind.solver, **_plain(kind.options)},
                                 mesh=kind.mesh_record(), readings=readings),
        "scene": scene.as_dict(),
        "headline": headline,
        "units": {"fields": kind.UNITS, "history": "SI (s, m, kg per radian, kg/s per radian)"},
        "outputs": {"fields": "fields.pvd", "vtu": [f for _, f in outputs],
                    "history": "history.csv", "figures": [Path(f).name for f in figures]},
        "steps": records,
        "history": history,
    }
    _write_csv(out / "history.csv", history)
    write_json_atomic(str(out / "summary.json"), summary)
    return summary


def load_summary(out_dir: str | Path) -> dict:
    with open(Path(out_dir) / "summary.json") as fh:
        return json.load(fh)


__all__ = ["run_scene", "SceneRunError", "SceneDirectoryError", "SceneFileError", "load_summary"]
