"""``growthref compare``: another code's output held against ours.

    growthref compare RESULT [RESULT ...] --against STUDY|crosscheck:CASE|scene:DIR
        [--field NAME=OURS[:UNIT] ...] [--time T] [--tol T] [--json PATH] [--plot PATH]

RESULT: a CSV with a header row (columns ``x``, then ``y``, ``z`` as the geometry needs,
``t`` where the problem is time-dependent, then one column per field), or any mesh file
meshio reads (VTU, XDMF, ...; point data), or a ParaView ``.pvd`` time series of them.
For a manufactured problem with no coordinates (an ODE in t: the ``collagen-time-*``
studies, whose domain is the time interval), a CSV with a column ``t`` and the field
columns only, one row per time (any number of times); a CSV with coordinate columns is
then bad input. ``--field NAME=OURS[:UNIT]`` maps a column / point-data array NAME of the
result to our quantity OURS, optionally stating its unit, which must be ours (no
conversion: a mismatch is an error); OURS may be ``Q[k]``, component k (row-major) of our
vector or tensor quantity Q (a CSV column holds one component). Without ``--field`` every
column that has the name of one of our quantities, or is named ``Q[k]`` for one, is
compared.

The reference (``--against``):
- a manufactured study of ``growthref converge --list`` (its exact fields, from the same
  sympy expressions the study uses: ``verification.mms_export``); our error band is 0;
- ``crosscheck:steady-layer-source`` (the exact solution of the FiPy cross-check's steady
  case) or ``crosscheck:transient-mm`` (our P2 SUPG BDF2 solution on 729 elements at
  t = 0.1, with its Richardson error estimate from 243 elements as our band);
- ``scene:DIR``, a run of one of our scenes (``growthref run NAME --out DIR``): its fields
  (``fields.pvd``) interpolated at the result's points with the Q1 shape functions of our
  mesh, at the output time equal to the result's; our band per field from the refinement
  triple when DIR holds one (``growthref run NAME --out DIR --convergence``: levels x0.5
  and x2), the grid convergence estimate of the error of DIR's run in the maximum norm,
  1.25 max|f - f_x2| 2^p / (2^p - 1) with p observed from the triple's maximum
  differences (a triple that does not converge gives no band and says so); without a
  triple the band is 0 and the report says so; to either, 64 eps of the field's largest
  value is added (the interpolation's round-off at our own nodes).

Reported per field: the maximum difference and where it is (coordinates, then t; of an
ODE: t, the row's time); the L2 difference (the FE
norm of the difference's P1/Q1 interpolant for a mesh; the root mean square over the
points for a CSV) and, for nodal data on a mesh, the H1 semi-norm; agreement when the
maximum difference is at most ``--tol`` plus our band. For several results (successive
meshes of the other code), its observed order from the maximum differences against
h = extent / n_points^(1/dim) (of an ODE: the time range / n_rows, so the order in the time
step). Exit 0 when every field of every result agrees, 1 when not,
2 on bad input (a missing field, mismatched units, points outside our domain or time
interval, a time-dependent reference without times, coordinates for an ODE: each named).
"""

from __future__ import annotations

import csv
import math
import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np


class CompareInputError(ValueError):
    """Bad input to ``compare``: named file, field, unit or point (exit code 2)."""


@dataclass
class Snapshot:
    source: str
    points: np.ndarray                       # (n, dim)
    t: float | None
    fields: dict[str, np.ndarray]            # name -> (n,) or (n, k)
    mesh: object | None = None               # meshio.Mesh when read from a mesh file
    times: np.ndarray | None = None          # (n,): one time per row, t None: a CSV of an
                                             # ODE in t (points (n, 0)), or one with
                                             # coordinates and several times (bad input)


@dataclass
class Reference:
    name: str
    dim: int
    bounds: tuple
    quantities: dict                         # ours -> (f(X (dim, n), t) -> (n,) | (k, n), unit)
    time_dependent: bool
    band: dict = field(default_factory=dict)  # ours -> our error band (same units)
    note: str = ""
    time_interval: tuple | None = None       # (t0, t1) s: the domain of an ODE (dim 0)


# ------------------------------------------------------------------ reading results
def read_result(path: str, time: float | None = None) -> list[Snapshot]:
    p = Path(path)
    if not p.exists():
        raise CompareInputError(f"{path}: no such file")
    ext = p.suffix.lower()
    if ext == ".csv":
        return [_read_csv(p, time)]
    if ext == ".pvd":
        root = ET.parse(p).getroot()
        out = []
        for ds in root.iter("DataSet"):
            f = p.parent / ds.get("file")
            out += [_read_mesh(f, float(ds.get("timestep")))]
        if not out:
            raise CompareInputError(f"{path}: no DataSet entries")
        return out
    return [_read_mesh(p, time)]


_CSV_HEADER = ("expected a header row starting with column 'x' (then y, z as needed, t if "
               "time-dependent, then fields)")


def _read_csv(p: Path, time: float | None) -> Snapshot:
    """A snapshot at one time (columns x[, y, z][, t], fields); a header with a column t
    and no coordinate (the CSV of an ODE in t): one time per row, ``times``."""
    with open(p, newline="") as fh:
        rows = list(csv.reader(fh))
    head = [h.strip() for h in rows[0]] if rows else []
    ode = bool(rows) and "x" not in rows[0] and "t" in head and not {"x", "y", "z"} & set(head)
    if not rows or ("x" not in rows[0] and not ode):
        raise CompareInputError(f"{p}: {_CSV_HEADER}; or, for a study with no coordinates "
                                f"(an ODE in t), columns t and the fields")
    try:
        data = np.array([[float(v) for v in r] for r in rows[1:] if r], dtype=float)
    except ValueError as exc:
        raise CompareInputError(f"{p}: a value is not a number ({exc})") from None
    if data.ndim != 2 or data.shape[1] != len(head):
        raise CompareInputError(f"{p}: every row must have {len(head)} values")
    cols = {h: data[:, i] for i, h in enumerate(head)}
    if ode:
        return Snapshot(str(p), np.zeros((data.shape[0], 0)), None,
                        {h: cols[h] for h in head if h != "t"}, times=cols["t"])
    coords = [c for c in ("x", "y", "z") if c in cols]
    pts = np.stack([cols[c] for c in coords], axis=1)
    t, times = time, None
    if "t" in cols:
        ts = np.unique(cols["t"])
        if ts.size == 1:
            t = float(ts[0])
        else:                # bad input, named by compare (which knows the reference)
            t, times = None, cols["t"]
    fields = {h: cols[h] for h in head if h not in ("x", "y", "z", "t")}
    return Snapshot(str(p), pts, t, fields, times=times)


def _read_mesh(p: Path, time: float | None) -> Snapshot:
    import meshio

    try:
        m = meshio.read(p)
    except Exception as exc:                 # meshio raises many kinds
        raise CompareInputError(f"{p}: meshio cannot read it ({exc})") from None
    pts = np.asarray(m.points, dtype=float)
    # drop trailing coordinates that are zero everywhere (a 1D or 2D mesh stored in 3D)
    dim = pts.shape[1]
    while dim > 1 and np.all(pts[:, dim - 1] == 0.0):
        dim -= 1
    return Snapshot(str(p), pts[:, :dim], time,
                    {k: np.asarray(v, dtype=float) for k, v in m.point_data.items()}, m)


# ------------------------------------------------------------------ references
def reference(target: str) -> Reference:
    if target.startswith("crosscheck:"):
        return _crosscheck_reference(target.split(":", 1)[1])
    if target.startswith("scene:"):
        return _scene_reference(target.split(":", 1)[1])
    return _study_reference(target)


class _SceneRun:
    """The fields of one scene run directory: output times, the Q1 mesh, nodal values."""

    def __init__(self, directory: Path):
        import meshio
        import skfem

        pvd = directory / "fields.pvd"
        if not (directory / "summary.json").is_file() or not pvd.is_file():
            raise CompareInputError(f"scene:{directory}: not a scene run directory (no "
                                    f"summary.json and fields.pvd; write one with "
                                    f"`growthref run NAME --out DIR`)")
        self.directory = directory
        self.files = {float(ds.get("timestep")): directory / ds.get("file")
                      for ds in ET.parse(pvd).getroot().iter("DataSet")}
        first = meshio.read(next(iter(self.files.values())))
        quads = [c for c in first.cells if c.type == "quad"]
        if len(quads) != 1 or len(first.cells) != 1:
            raise CompareInputError(f"scene:{directory}: expected one block of Q1 quads, "
                                    f"found {[c.type for c in first.cells]}")
        pts = np.asarray(first.points[:, :2], dtype=float)
        self.mesh = skfem.MeshQuad(pts.T.copy(), quads[0].data.T.copy())
        self.basis = skfem.Basis(self.mesh, skfem.ElementQuad1())
        self.names = {k: np.asarray(v).shape[1:] for k, v in first.point_data.items()}
        self._values: dict[float, dict] = {}
        self._probes: tuple | None = None      # (points, the Q1 probe matrix at them)

    def at_time(self, t: float) -> dict:
        times = np.array(sorted(self.files))
        k = int(np.argmin(np.abs(times - t)))
        if abs(times[k] - t) > 1e-9 * max(1.0, abs(t)):
            raise CompareInputError(f"scene:{self.directory}: no output at t = {t:g} s (ours: "
                                    f"{', '.join(f'{v:g}' for v in times)} s)")
        if times[k] not in self._values:
            import meshio

            m = meshio.read(self.files[times[k]])
            self._values[times[k]] = {n: np.asarray(v, dtype=float)
                                      for n, v in m.point_data.items()}
        return self._values[times[k]]

    def interpolate(self, name: str, X: np.ndarray, t: float) -> np.ndarray:
        """(n,) or (k, n) at the points X (2, n): Q1 interpolation on our mesh."""
        X = np.asarray(X, dtype=float)
        if self._probes is None or not np.array_equal(self._probes[0], X):
            self._probes = (X.copy(), self.basis.probes(X))  # every field and time reuses it
        P = self._probes[1]
        v = self.at_time(t)[name]
        return P @ v if v.ndim == 1 else (P @ v).T


def _scene_band(run: _SceneRun, directory: Path) -> tuple[dict, str]:
    """Per field, the GCI estimate of the error of ``run`` from levels x0.5 and x2 (module
    docstring), over the output times the three share; ({}, why) without a triple."""
    levels = [directory / "levels" / name for name in ("x0.5", "x2")]
    if not all((d / "fields.pvd").is_file() for d in levels):
        return {}, "no refinement triple in the run directory (run it with --convergence): " \
                   "our band is 0"
    coarse, fine = (_SceneRun(d) for d in levels)
    X = run.mesh.p
    band, notes = {}, []
    shared = sorted(set(run.files) & set(coarse.files) & set(fine.files))
    for name in run.names:
        d_cm = d_mf = 0.0
        for t in shared:
            f_m = run.at_time(t)[name]
            f_c = coarse.interpolate(name, X, t)
            f_f = fine.interpolate(name, X, t)
            f_c, f_f = (a if a.ndim == 1 else a.T for a in (f_c, f_f))
            d_cm = max(d_cm, float(np.max(np.abs(f_m - f_c))))
            d_mf = max(d_mf, float(np.max(np.abs(f_f - f_m))))
        if d_mf == 0.0:
            band[name] = 0.0
        elif d_cm <= d_mf:
            notes.append(f"{name}: the triple does not converge (max differences "
                         f"{d_cm:.3g}, {d_mf:.3g}): no band")
        else:
            p = math.log(d_cm / d_mf) / math.log(2.0)
            band[name] = 1.25 * d_mf * 2.0**p / (2.0**p - 1.0)
    return band, "; ".join(notes) or (f"our band from the refinement triple at "
                                      f"t = {', '.join(f'{t:g}' for t in shared)} s")


def _scene_reference(path: str) -> Reference:
    directory = Path(path)
    run = _SceneRun(directory)
    band, band_note = _scene_band(run, directory)
    units = {}
    try:
        import json

        with open(directory / "summary.json") as fh:
            units = json.load(fh).get("units", {}).get("fields", {})
    except (OSError, ValueError):
        pass
    # the interpolation's own round-off at our nodes: 64 eps of the field's largest value
    # over the output times (a result equal to ours must agree at --tol 0)
    for name in run.names:
        size = max(float(np.max(np.abs(run.at_time(t)[name]))) for t in run.files)
        band[name] = band.get(name, 0.0) + 64 * np.finfo(float).eps * size
    quantities = {name: ((lambda X, t, n=name: run.interpolate(n, X, t)),
                         units.get(name, "see summary.json")) for name in run.names}
    lo, hi = run.mesh.p.min(axis=1), run.mesh.p.max(axis=1)
    return Reference(f"scene:{directory}", 2, tuple(zip(lo.tolist(), hi.tolist())),
                     quantities, True, band=band,
                     note=f"our scene run in {directory}, Q1 interpolation; {band_note}")


def _study_reference(study: str) -> Reference:
    import sympy as sp

    from verification.mms_export import NOT_EXPORTABLE, exporters, manufactured_problem

    if study in NOT_EXPORTABLE:
        raise CompareInputError(f"--against {study}: {NOT_EXPORTABLE[study]}")
    if study not in exporters():
        raise CompareInputError(f"--against {study}: not a manufactured study (see `growthref "
                                f"mms export --list`) nor crosscheck:steady-layer-source / "
                                f"crosscheck:transient-mm")
    mp = manufactured_problem(study)
    X, T = tuple(mp.coordinates), mp.time
    quantities, dependent = {}, False
    for name, q in mp.quantities.items():
        definitions, comps = q.program            # the body force: a program (mms_export)
        dependent |= any(T in sp.sympify(c).free_symbols
                         for c in comps + [e for _, e in definitions])
        f = sp.lambdify(X + (T,), comps, modules="numpy",
                        cse=(lambda _e, d=definitions, c=comps: (d, c)) if definitions
                        else False)

        def evaluate(Xv, t, f=f, n=len(comps)):
            vals = f(*Xv, t if t is not None else 0.0)
            arr = np.array([np.broadcast_to(v, Xv.shape[1:]) for v in vals], dtype=float)
            return arr[0] if n == 1 else arr
        quantities[name] = (evaluate, q.unit)
    return Reference(study, len(X), tuple(mp.bounds), quantities, dependent,
                     note=f"the exact fields of the manufactured study {study}",
                     time_interval=None if X else mp.time_interval)


def _crosscheck_reference(case: str) -> Reference:
    from verification import fipy_crosscheck as fc

    if case == "steady-layer-source":
        exact = fc._steady_exact(50.0)[0]
        return Reference("crosscheck:steady-layer-source", 1, ((0.0, 1.0),),
                         {"u": (lambda X, t: np.asarray(exact(X[0]), dtype=float), "1")},
                         False, band={"u": 0.0},
                         note="the exact solution of the FiPy cross-check's steady case")
    if case == "transient-mm":
        n, coarse = 729, 243
        fine = fc.ours_transient(n, max(4, n // 6))
        mid = fc.ours_transient(coarse, max(4, coarse // 6))
        xc = (np.arange(coarse) + 0.5) / coarse
        band = float(np.max(np.abs(fine(xc) - mid(xc))) / (3.0 ** 2 - 1.0))
        return Reference("crosscheck:transient-mm", 1, ((0.0, 1.0),),
                         {"u": (lambda X, t: np.asarray(fine(X[0]), dtype=float), "1")},
                         False, band={"u": band},
                         note=f"our P2 SUPG BDF2 solution on {n} elements at t = {fc.T_END} s;"
                              f" band: Richardson from {coarse} elements, order 2")
    raise CompareInputError(f"--against crosscheck:{case}: the cases are steady-layer-source, "
                            f"transient-mm")


# ------------------------------------------------------------------ comparing
def parse_field_map(items: list[str]) -> dict[str, tuple[str, str | None]]:
    out = {}
    for it in items:
        if "=" not in it:
            raise CompareInputError(f"--field {it!r}: expected NAME=OURS[:UNIT]")
        name, rhs = it.split("=", 1)
        ours, _, unit = rhs.partition(":")
        out[name.strip()] = (ours.strip(), unit.strip() or None)
    return out


def _norms(snap: Snapshot, diff: np.ndarray) -> dict:
    """L2 (FE on a mesh, RMS over points otherwise) and, on a mesh, the H1 semi-norm."""
    pointwise = np.abs(diff) if diff.ndim == 1 else np.linalg.norm(diff, axis=1)
    i = int(np.argmax(pointwise))
    out = {"max": float(pointwise[i]), "where_max": snap.points[i].tolist()}
    if snap.times is not None:                      # an ODE: the row's time
        out["where_max"] = out["where_max"] + [float(snap.times[i])]
    elif snap.t is not None:
        out["where_max"] = out["where_max"] + [snap.t]
    fe = _fe_norms(snap, diff) if snap.mesh is not None else None
    if fe is None:
        out["L2"] = float(np.sqrt(np.mean(pointwise ** 2)))
        out["L2_kind"] = "root mean square over the points"
    else:
        out.update(fe)
        out["L2_kind"] = "finite-element norm of the P1/Q1 interpolant of the difference"
    return out


def _fe_norms(snap: Snapshot, diff: np.ndarray) -> dict | None:
    import skfem
    from skfem.helpers import dot, grad
    from skfem.io.meshio import from_meshio

    try:
        mesh = from_meshio(snap.mesh)
    except Exception:
        return None
    if mesh.p.shape[1] != snap.points.shape[0]:
        return None
    elem = {skfem.MeshLine: skfem.ElementLineP1, skfem.MeshTri: skfem.ElementTriP1,
            skfem.MeshQuad: skfem.ElementQuad1, skfem.MeshTet: skfem.ElementTetP1,
            skfem.MeshHex: skfem.ElementHex1}.get(type(mesh))
    if elem is None:
        return None
    basis = skfem.Basis(mesh, elem())
    comps = [diff] if diff.ndim == 1 else [diff[:, k] for k in range(diff.shape[1])]
    l2 = h1 = 0.0
    for c in comps:
        w = basis.interpolate(c)
        l2 += float(skfem.Functional(lambda wv: wv["e"] ** 2).assemble(basis, e=w))
        h1 += float(skfem.Functional(lambda wv: dot(grad(wv["e"]), grad(wv["e"])))
                    .assemble(basis, e=w))
    return {"L2": math.sqrt(l2), "H1_semi": math.sqrt(h1)}


_COMPONENT = re.compile(r"(\w+)\[(\d+)\]")


def _ours(ref: Reference, ours: str):
    """(f, unit, component) of our quantity ``ours``: a name, or ``Q[k]`` (component k,
    row-major, of the quantity Q); None when we have no such quantity."""
    if ours in ref.quantities:
        return (*ref.quantities[ours], None)
    m = _COMPONENT.fullmatch(ours)
    if m and m[1] in ref.quantities:
        return (*ref.quantities[m[1]], int(m[2]))
    return None


def _our_values(ref: Reference, ours: str, snap: Snapshot) -> np.ndarray:
    """Our ``ours`` at the snapshot's points (and times): (n,) or (n, k)."""
    f, _, k = _ours(ref, ours)
    mine = f(snap.points.T, snap.times if snap.times is not None else snap.t)
    if k is not None:
        if mine.ndim == 1 or k >= mine.shape[0]:
            raise CompareInputError(f"{ours}: our {_COMPONENT.fullmatch(ours)[1]} has "
                                    f"{1 if mine.ndim == 1 else mine.shape[0]} component(s)")
        return mine[k]
    return mine if mine.ndim == 1 else mine.T


def _check_points(snap: Snapshot, ref: Reference) -> None:
    """The snapshot's coordinates (or, for an ODE in t, its times) in our domain."""
    if ref.dim == 0 and snap.points.shape[1]:
        span = ("" if ref.time_interval is None else
                " t in [{:g}, {:g}] s".format(*ref.time_interval))
        raise CompareInputError(
            f"{snap.source}: {ref.name} is an ODE in t with no coordinates (its domain: the "
            f"time interval{span}); the result has {snap.points.shape[1]} coordinate(s) "
            f"({', '.join('xyz'[:snap.points.shape[1]])}): give a CSV with a column t and "
            f"the field columns only")
    if snap.points.shape[1] == 0 and ref.dim:
        raise CompareInputError(f"{snap.source}: {_CSV_HEADER}: {ref.name} has {ref.dim} "
                                f"coordinates (columns t and fields alone are for a study "
                                f"with none, an ODE in t)")
    if snap.points.shape[1] and snap.times is not None:
        raise CompareInputError(f"{snap.source}: column t holds {np.unique(snap.times).size} "
                                f"times; give one time per file (or a .pvd series)")
    if snap.points.shape[1] != ref.dim:
        raise CompareInputError(f"{snap.source}: {snap.points.shape[1]} coordinates, "
                                f"{ref.name} has {ref.dim}")
    for k, (lo, hi) in enumerate(ref.bounds):
        slack = 1e-9 * max(hi - lo, 1e-300)
        bad = np.flatnonzero((snap.points[:, k] < lo - slack)
                             | (snap.points[:, k] > hi + slack))
        if bad.size:
            raise CompareInputError(
                f"{snap.source}: point {bad[0]} at {snap.points[bad[0]].tolist()} is "
                f"outside our domain ({'xyz'[k]} in [{lo:g}, {hi:g}])")
    if snap.times is not None and ref.time_interval is not None:
        lo, hi = ref.time_interval
        slack = 1e-9 * max(hi - lo, 1e-300)
        bad = np.flatnonzero((snap.times < lo - slack) | (snap.times > hi + slack))
        if bad.size:
            raise CompareInputError(f"{snap.source}: row {bad[0]} at t = {snap.times[bad[0]]:g}"
                                    f" s is outside the time interval of {ref.name} "
                                    f"(t in [{lo:g}, {hi:g}] s)")


def compare(snaps: list[Snapshot], ref: Reference, field_map: dict, tol: float) -> dict:
    results = []
    for snap in snaps:
        _check_points(snap, ref)
        if ref.time_dependent and snap.t is None and snap.times is None:
            raise CompareInputError(f"{snap.source}: {ref.name} depends on time: give a "
                                    f"column t, a .pvd series, or --time")
        mapping = field_map or {n: (n, None) for n in snap.fields
                                if _ours(ref, n) is not None}
        if not mapping:
            raise CompareInputError(f"{snap.source}: no field to compare: its fields "
                                    f"{sorted(snap.fields)}, ours {sorted(ref.quantities)} "
                                    f"(map them with --field NAME=OURS)")
        fields = {}
        for name, (ours, unit) in mapping.items():
            if name not in snap.fields:
                raise CompareInputError(f"{snap.source}: no field {name!r} (it has "
                                        f"{sorted(snap.fields)})")
            if _ours(ref, ours) is None:
                raise CompareInputError(f"--field {name}={ours}: we have no quantity "
                                        f"{ours!r} ({sorted(ref.quantities)})")
            _, our_unit, _ = _ours(ref, ours)
            if unit is not None and unit != our_unit:
                raise CompareInputError(f"--field {name}={ours}:{unit}: the unit of {ours} is "
                                        f"{our_unit!r}, not {unit!r} (no conversion is made)")
            theirs = snap.fields[name]
            mine = _our_values(ref, ours, snap)
            if mine.shape != theirs.shape:
                raise CompareInputError(f"{snap.source}: field {name} has shape "
                                        f"{theirs.shape}, our {ours} has {mine.shape}"
                                        + (f" (a column holds one component: name it "
                                           f"{ours}[k])" if theirs.ndim == 1 else ""))
            r = _norms(snap, theirs - mine)
            r["band"] = float(ref.band.get(ours, 0.0))
            r["tolerance"] = float(tol + r["band"])
            r["agrees"] = bool(r["max"] <= r["tolerance"])
            r["ours"] = ours
            fields[name] = r
        n, dim = snap.points.shape
        entry = {"source": snap.source, "t": snap.t, "n_points": n}
        if snap.times is not None:               # an ODE: h is the time step's scale
            extent, dim = float(np.ptp(snap.times)), 1
            entry["t_range"] = [float(snap.times.min()), float(snap.times.max())]
        else:
            extent = float(np.max(np.ptp(snap.points, axis=0)))
        entry.update({"h": extent / n ** (1.0 / dim), "fields": fields,
                      "agrees": all(v["agrees"] for v in fields.values())})
        results.append(entry)
    out = {"agrees": all(r["agrees"] for r in results), "against": ref.name,
           "reference": ref.note, "fields": results[-1]["fields"], "results": results}
    if len(results) >= 2:
        from verification.convergence import fitted_order

        orders = {}
        for name in results[-1]["fields"]:
            h = [r["h"] for r in results]
            e = [r["fields"][name]["max"] for r in results]
            if all(v > 0 for v in e + h) and len(set(h)) == len(h):
                orders[name] = {
                    "fit": float(fitted_order(h, e)),
                    "finest_pair": float(math.log(e[-2] / e[-1]) / math.log(h[-2] / h[-1]))}
        out["observed_order"] = orders
    return out


def text(report: dict) -> list[str]:
    lines = [f"against {report['against']}: {report['reference']}"]
    for r in report["results"]:
        for name, v in r["fields"].items():
            where = ", ".join(f"{c:.4g}" for c in v["where_max"])
            where = f"t = {where}" if "t_range" in r else f"({where})"     # an ODE: its t
            lines.append(f"  {Path(r['source']).name} {name} (ours {v['ours']}): max "
                         f"{v['max']:.3e} at {where}, L2 {v['L2']:.3e}"
                         + (f", H1 {v['H1_semi']:.3e}" if "H1_semi" in v else "")
                         + f"; tolerance {v['tolerance']:.3e}: "
                         + ("agrees" if v["agrees"] else "DISAGREES"))
    for name, p in report.get("observed_order", {}).items():
        lines.append(f"  observed order of {name} (max difference): {p['fit']:.2f} fitted over "
                     f"the results, {p['finest_pair']:.2f} over the finest pair")
    lines.append("agrees" if report["agrees"] else "does not agree")
    return lines


def plot(report: dict, snaps: list[Snapshot], ref: Reference, path: str) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from verification.convergence import save_figure_atomic

    fig, ax = plt.subplots(figsize=(7, 4.2))
    for snap, r in zip(snaps, report["results"]):
        for name, v in r["fields"].items():
            d = snap.fields[name] - _our_values(ref, v["ours"], snap)
            d = d if d.ndim == 1 else np.linalg.norm(d, axis=1)
            if snap.times is not None or snap.points.shape[1] == 1:     # along t or x
                s = snap.times if snap.times is not None else snap.points[:, 0]
                order = np.argsort(s)
                ax.plot(s[order], d[order], "-", label=f"{Path(snap.source).name}: {name}")
            else:
                ax.plot(np.abs(d), ".", ms=2, label=f"{Path(snap.source).name}: {name}")
            ax.axhline(v["tolerance"], color="k", lw=0.6)
            ax.axhline(-v["tolerance"], color="k", lw=0.6)
    ax.set_xlabel("t (s)" if snaps[0].times is not None else
                  "x" if snaps[0].points.shape[1] == 1 else "point index")
    ax.set_ylabel("theirs - ours (the field's units)")
    ax.set_title(f"compare against {report['against']}: "
                 f"{'agrees' if report['agrees'] else 'does not agree'} (black: tolerance)",
                 fontsize=9)
    ax.legend(fontsize=7)
    fig.tight_layout()
    save_figure_atomic(fig, path)
    plt.close(fig)
