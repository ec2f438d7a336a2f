"""Discretisation-error bands of a scene's headline quantities from a refinement triple.

``convergence(scene, out_dir)`` runs the scene's mesh halved and doubled (its kind's
``REFINE``: element counts multiplied by 0.5 and 2, element sizes divided by them;
``DIR/levels/x0.5``, ``DIR/levels/x2``; a completed level of exactly that scene is
reused, so an interrupted study continues), and returns, for every scalar headline
quantity, the grid convergence index of the finest level (Roache: GCI = 1.25 |f_1 - f_2| /
(2^p - 1), p observed from the triple) with the three values; an oscillating triple gets
its largest spread as band, and one whose differences grow under refinement (observed
order <= 0) gets none and says so.
"""

from __future__ import annotations

import math
from pathlib import Path

LEVELS = (("x0.5", 0.5), ("x2", 2.0))


def flat_scalars(d: dict, prefix: str = "") -> dict[str, float]:
    """Every float of a nested headline, keyed by its dotted path (not the time at which
    the fields were taken, ``time_s``: an input)."""
    out = {}
    for k, v in d.items():
        if k == "time_s":
            continue
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(flat_scalars(v, key + "."))
        elif isinstance(v, float) and math.isfinite(v):
            out[key] = v
    return out


def gci(coarse: float, medium: float, fine: float, ratio: float = 2.0) -> dict:
    """The grid convergence index of the finest of three levels (module docstring)."""
    values = [coarse, medium, fine]
    e32, e21 = coarse - medium, medium - fine
    if e21 == 0.0:
        return {"band": 0.0, "order": None, "converging": True, "oscillating": False,
                "values": values}
    if e32 == 0.0 or e32 / e21 <= 0.0:
        spread = max(abs(coarse - fine), abs(medium - fine))
        return {"band": spread, "order": None, "converging": False, "oscillating": True,
                "values": values}
    p = math.log(abs(e32 / e21)) / math.log(ratio)
    if p <= 0.0:
        return {"band": None, "order": p, "converging": False, "oscillating": False,
                "values": values}
    return {"band": 1.25 * abs(e21) / (ratio ** p - 1.0), "order": p, "converging": True,
            "oscillating": False, "values": values}


def run_or_reuse(scene, out: Path, *, progress: bool = False) -> dict:
    """A completed run of exactly this scene in ``out`` is reused; anything else there is
    ``run_scene``'s to refuse."""
    from verification.paper_scenes.runner import load_summary, run_scene

    if (Path(out) / "summary.json").exists():
        s = load_summary(out)
        if s["scene"]["parameters"] == scene.params:
            return s
    return run_scene(scene, out, progress=progress)


def refinement(scene) -> dict[str, str]:
    """The scene's refinement parameters: ``{key of [mesh]: "count" | "size"}``, from its
    kind's ``REFINE`` (counts are multiplied by the refinement factor, sizes divided)."""
    from verification.paper_scenes.schema import KINDS

    return dict(getattr(KINDS[scene.kind], "REFINE", {}))


def run_level(path: str, quick: bool, overrides: dict, out: str,
              progress: bool = False) -> dict:
    """One level of a triple: the scene file ``path`` with ``overrides``, run (or reused)
    in ``out``; its headline (a dask task, and the serial path)."""
    from verification.paper_scenes import load_scene

    lv = load_scene(path, quick=quick, overrides=overrides)
    return run_or_reuse(lv, Path(out), progress=progress)["headline"]


def convergence(scene, out_dir, base_summary: dict, *, progress: bool = False,
                scheduler: str | None = None, workers: int | None = None) -> dict:
    """Bands of every scalar headline of ``base_summary`` (the run of ``scene`` itself).
    ``scheduler`` / ``workers``: the two levels as tasks on dask.distributed
    (``verification.distributed.map_tasks``: "local" or an address), else one after
    the other here; the levels are the same runs either way."""
    from verification.distributed import map_tasks

    refine = refinement(scene)
    if not refine or "headline" not in base_summary:
        raise ValueError(f"scene {scene.name} declares no refinement parameters or has no "
                         f"headline quantities to refine")
    jobs, counts = [], {k: [] for k in refine}
    for tag, f in LEVELS:
        over = dict(scene.overrides)
        for k, how in refine.items():
            v = scene.value("mesh", k)
            n = max(1, int(round(v * f))) if how == "count" else v / f
            over[f"mesh.{k}"] = n
            counts[k].append(n)
        jobs.append((str(scene.path), scene.quick, over, str(Path(out_dir) / "levels" / tag)))
    here = scheduler is None and workers is None          # progress bars only in this process
    raw, _ = map_tasks(run_level, [job + (progress and here,) for job in jobs],
                       scheduler=scheduler, workers=workers)
    heads = [flat_scalars(h) for h in raw]
    base = flat_scalars(base_summary["headline"])
    for k in refine:
        counts[k].insert(1, scene.value("mesh", k))
    return {"levels": counts, "quantities": {
        k: gci(heads[0][k], base[k], heads[1][k]) for k in base
        if k in heads[0] and k in heads[1]}}


def add_bands(scene, out_dir, summary: dict, *, progress: bool = False,
              scheduler: str | None = None, workers: int | None = None) -> dict:
    """Run the triple and write the bands into ``out_dir/summary.json`` (``"bands"``)."""
    from verification.convergence import write_json_atomic

    summary["bands"] = convergence(scene, out_dir, summary, progress=progress,
                                   scheduler=scheduler, workers=workers)
    write_json_atomic(str(Path(out_dir) / "summary.json"), summary)
    return summary
