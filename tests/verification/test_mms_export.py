"""Exported manufactured problems (``verification.mms_export``) against the studies.

For a transport (solute, fluid), a mechanics and a coupled study, the JSON (srepr parsed
back), the Python module and the C source (compiled with the machine's ``cc``, loaded with
ctypes) are evaluated at seeded random points of the domain and held against the study's
own numerical functions (where the study has one for the quantity) and against the
registry's sympy expression lambdified in-process, to 1e-12 relative (max |a - b| over the
points and components, divided by max |b|). The body force b0 = -DIV P of the mechanics
(axisymmetric and 3D) and coupled studies, a program of subexpressions, is held so against
the study's complex-step body_force. Negative controls: one coefficient of a forcing times
1.1, and the body force without its hoop terms (P_rR - P_thTh)/R, P_zR/R, are seen by every
format. The command line: ``--list``, bad names, bad --out.
"""

import ast
import ctypes
import functools
import importlib.util
import json
import shutil
import subprocess

import numpy as np
import pytest
import sympy as sp

from reference.cli import main
from verification import mms_export as mx
from verification.convergence import load_studies

REL = 1e-12
N_POINTS = 12
STUDIES = (
    "solute-axi-p1-tensor-advective",     # transport: solute, tensor D-bar
    "solute-1d-time-bdf2",                # transport: solute, time dependent
    "fluid-axi-p1-space",                 # transport: fluid, cavitation Piecewise
    "fluid-ref-1d-p1-space",              # transport: fluid, reference configuration
    "mech-axi-q1-upper",                  # mechanics (axisymmetric; 3D body force below)
    "coupled-axi-q1-upper-transient",     # coupled, time dependent
)
CC = shutil.which("cc")
problem_of = functools.cache(mx.manufactured_problem)      # built once per test module


def relative_error(a, b) -> float:
    """max |a - b| / max |b| (max |a - b| when b is identically 0)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    assert a.shape == b.shape, (a.shape, b.shape)
    scale = np.max(np.abs(b))
    err = np.max(np.abs(a - b))
    return float(err / scale) if scale > 0 else float(err)


def sample(problem, seed: int = 20240611):
    """Random points of the domain (off the axis r = 0) and times in [0, 0.5]."""
    rng = np.random.default_rng(seed)
    lo = np.array([max(a, 0.05) if problem.geometry == "axisymmetric" and i == 0 else a
                   for i, (a, _) in enumerate(problem.bounds)])
    hi = np.array([b for _, b in problem.bounds])
    X = lo[:, None] + (hi - lo)[:, None] * rng.random((len(lo), N_POINTS))
    t = 0.5 * rng.random(N_POINTS)
    return X, t


def lambdified(problem, q):
    """The registry's expression lambdified in-process: f(X, t) -> shape + (n,); a
    program (the body force) through its subexpressions."""
    definitions, comps = q.program
    f = sp.lambdify(list(problem.coordinates) + [problem.time], comps, "numpy",
                    cse=(lambda _: (definitions, comps)) if definitions else False)

    def call(X, t):
        vals = [np.broadcast_to(np.asarray(v, float), t.shape) for v in f(*X, t)]
        return np.stack(vals).reshape(q.shape + t.shape)
    return call


def load_python(path):
    spec = importlib.util.spec_from_file_location(path.stem, path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def compile_c(c_path):
    """Compile with ``cc -O2 -c`` (warnings enabled: none may appear) and as a shared
    library for ctypes."""
    obj, lib = c_path.with_suffix(".o"), c_path.with_suffix(".so")
    res = subprocess.run([CC, "-O2", "-std=c99", "-Wall", "-Wextra", "-pedantic", "-c",
                          str(c_path), "-o", str(obj)], capture_output=True, text=True,
                         timeout=120, check=False)
    assert res.returncode == 0 and not res.stderr.strip(), res.stderr
    res = subprocess.run([CC, "-O2", "-fPIC", "-shared", str(c_path), "-o", str(lib), "-lm"],
                         capture_output=True, text=True, timeout=120, check=False)
    assert res.returncode == 0, res.stderr
    return ctypes.CDLL(str(lib))


def c_function(lib, problem, name):
    """The exported C function as f(X, t) -> shape + (n,), one call per point."""
    q = problem.quantities[name]
    f = getattr(lib, f"{problem.stem}_{name}")
    nargs = len(problem.arguments)
    n = len(q.components)
    if q.shape:
        f.restype, f.argtypes = None, [ctypes.c_double] * nargs + [ctypes.POINTER(ctypes.c_double)]
    else:
        f.restype, f.argtypes = ctypes.c_double, [ctypes.c_double] * nargs

    def call(X, t):
        vals = []
        for k in range(t.size):
            args = [float(v) for v in X[:, k]] + [float(t[k])]
            if q.shape:
                out = (ctypes.c_double * n)()
                f(*args, out)
                vals.append(np.array(out[:]))
            else:
                vals.append(np.array([f(*args)]))
        return np.stack(vals, axis=-1).reshape(q.shape + t.shape)
    return call


def json_function(record, name, form="srepr"):
    """The JSON quantity parsed back with sympy (``srepr``, or ``infix`` with ``^`` read as
    ``**``), lambdified on the JSON's symbol table."""
    syms = [sp.Symbol(s["name"], **s["assumptions"])
            for s in record["symbols"]["coordinates"] + [record["symbols"]["time"]]]
    q = record["quantities"][name]
    table = {str(s): s for s in syms}

    def parse(entry):
        if form == "srepr":
            return sp.sympify(entry["srepr"])
        return sp.parse_expr(entry["infix"].replace("^", "**"), local_dict=table)

    definitions = []
    for entry in q.get("subexpressions", []):         # in order, each of the names before
        e, s = parse(entry), sp.Symbol(entry["name"])
        assert e.free_symbols <= set(table.values()), f"{name}: {s} uses unknown names"
        definitions.append((s, e))
        table[entry["name"]] = s
    comps = [parse(c) for c in q["components"]]
    for c in comps:
        assert c.free_symbols <= set(table.values()), f"{name}: symbols outside the table"
    f = sp.lambdify(syms, comps, "numpy",
                    cse=(lambda _: (definitions, comps)) if definitions else False)
    shape = tuple(q["shape"])

    def call(X, t):
        vals = [np.broadcast_to(np.asarray(v, float), t.shape) for v in f(*X, t)]
        return np.stack(vals).reshape(shape + t.shape)
    return call


def write_all(problem, directory):
    paths = {fmt: mx.export(problem, fmt, str(directory)) for fmt in mx.FORMATS}
    return {"json": json.loads(open(paths["json"][0]).read()),
            "python": load_python(directory / f"{problem.stem}.py"),
            "c_path": directory / f"{problem.stem}.c"}


@pytest.fixture(scope="module", params=STUDIES)
def exported(request, tmp_path_factory):
    problem = problem_of(request.param)
    out = write_all(problem, tmp_path_factory.mktemp(problem.stem))
    out["problem"] = problem
    out["study"] = problem.study_functions()
    out["points"] = sample(problem)
    return out


def references(exported):
    """name -> (reference values, what they are): the study's own function where it has
    one, else the registry's sympy expression lambdified in-process."""
    problem, (X, t) = exported["problem"], exported["points"]
    out = {}
    for name, q in problem.quantities.items():
        mine = lambdified(problem, q)(X, t)
        if name in exported["study"]:
            theirs = np.asarray(exported["study"][name](X, t), float).reshape(mine.shape)
            # the registry's expression is the study's: same values
            assert relative_error(mine, theirs) <= REL, f"{problem.study} {name}"
            out[name] = theirs
        else:
            out[name] = mine
    return out


def test_registry_expressions_are_the_studies(exported):
    references(exported)              # asserts the agreement
    problem = exported["problem"]
    study, quantities = exported["study"], problem.quantities
    # every numerical function of the study names an exported quantity, checked above
    assert study and set(study) <= set(quantities)
    if problem.family in ("mechanics", "coupled"):
        # the body force is exported and held against the study's complex-step b0
        assert "body_force" in study and "body_force" in quantities
        assert "body_force" not in problem.gaps
        assert quantities["body_force"].shape == (len(problem.coordinates),)


def test_python_export_matches_the_study(exported):
    problem, (X, t), mod = exported["problem"], exported["points"], exported["python"]
    for name, ref in references(exported).items():
        got = getattr(mod, name)(*X, t)
        assert got.shape == ref.shape, name
        assert relative_error(got, ref) <= REL, f"{problem.study}: python {name}"
    imported = {n.names[0].name.split(".")[0] for n in ast.walk(ast.parse(
        (exported["c_path"].with_suffix(".py")).read_text())) if isinstance(n, ast.Import)}
    assert imported == {"numpy"}, "the Python export may import numpy only"


def test_json_export_matches_the_study(exported):
    problem, (X, t), record = exported["problem"], exported["points"], exported["json"]
    assert record["schema"] == mx.SCHEMA and record["study"] == problem.study
    assert set(record["quantities"]) == set(problem.quantities)
    for name, ref in references(exported).items():
        for form in ("srepr", "infix"):
            assert relative_error(json_function(record, name, form)(X, t), ref) <= REL, \
                f"{problem.study}: json {form} {name}"
        assert record["quantities"][name]["unit"]


@pytest.mark.skipif(CC is None, reason="no C compiler `cc` on this machine")
def test_c_export_compiles_and_matches_the_study(exported):
    problem, (X, t) = exported["problem"], exported["points"]
    lib = compile_c(exported["c_path"])
    for name, ref in references(exported).items():
        assert relative_error(c_function(lib, problem, name)(X, t), ref) <= REL, \
            f"{problem.study}: C {name}"


def _perturbed(problem, name):
    """``problem`` with one coefficient of quantity ``name`` times 1.1."""
    q = problem.quantities[name]
    expr = q.components[0]
    atom = next(a for a in sorted(expr.atoms(sp.Number), key=str) if abs(a) not in (0, 1))
    bad = expr.xreplace({atom: atom * sp.Rational(11, 10)})
    assert bad != expr
    quantities = dict(problem.quantities, **{name: mx.Quantity(bad, q.unit, q.description)})
    return mx.ManufacturedProblem(**{**vars(problem), "quantities": quantities,
                                     "study": problem.study + "-perturbed"})


def test_negative_control_a_perturbed_coefficient_is_seen(tmp_path):
    problem = mx.manufactured_problem("solute-axi-p1-tensor-advective")
    bad = _perturbed(problem, "forcing")
    ex = write_all(bad, tmp_path)
    X, t = sample(problem)
    ref = problem.study_functions()["forcing"](X, t)
    got = {"python": ex["python"].forcing(*X, t),
           "json": json_function(ex["json"], "forcing")(X, t)}
    if CC is not None:
        got["c"] = c_function(compile_c(ex["c_path"]), bad, "forcing")(X, t)
    for fmt, val in got.items():
        assert relative_error(val, ref) > 1e-4, f"{fmt}: the perturbation went unseen"
    # the unperturbed quantities still agree
    assert relative_error(ex["python"].rho_s(*X, t), problem.study_functions()["rho_s"](X, t)) \
        <= REL


def test_every_study_is_exportable_or_named_with_its_reason():
    studies = set(load_studies())
    table = set(mx.exporters())
    assert table <= studies, f"not studies: {sorted(table - studies)}"
    assert studies - table == set(mx.NOT_EXPORTABLE), sorted(studies - table)
    families = {family for family, _ in mx.exporters().values()}
    assert families == {"solute", "fluid", "mechanics", "coupled"}


def formats_of(problem, ex, name):
    """quantity ``name`` of the exports ``ex`` of ``problem``, by format: f(X, t)."""
    out = {"python": lambda X, t: getattr(ex["python"], name)(*X, t),
           "json srepr": json_function(ex["json"], name),
           "json infix": json_function(ex["json"], name, "infix")}
    if CC is not None:
        out["c"] = c_function(compile_c(ex["c_path"]), problem, name)
    return out


def test_3d_body_force_in_every_format(tmp_path):
    """A 3D mechanics study's b0 (the exporter's code path; u and b0 only, P's export is
    the axisymmetric study's above) against the study's complex-step body force."""
    full = problem_of("mech-3d-q1-upper")
    assert "body_force" not in full.gaps
    problem = mx.ManufacturedProblem(**{**vars(full), "quantities": {
        k: full.quantities[k] for k in ("u", "body_force")}})
    ex = write_all(problem, tmp_path)
    X, t = sample(problem)
    study = problem.study_functions()
    for name in ("u", "body_force"):
        ref = study[name](X, t)
        assert relative_error(lambdified(problem, problem.quantities[name])(X, t), ref) <= REL
        for fmt, f in formats_of(problem, ex, name).items():
            assert relative_error(f(X, t), ref) <= REL, f"3D {fmt} {name}"


def test_negative_control_body_force_without_hoop_terms_is_seen(tmp_path):
    """b0 without (P_rR - P_thTh)/R and P_zR/R, exported in every format, disagrees with the
    study's body force; the right one agrees (the same points)."""
    problem = problem_of("mech-axi-q1-upper")
    P = sp.Matrix(3, 3, problem.quantities["P"].components)
    q = problem.quantities["body_force"]
    bad_q = mx._body_force(P, problem.coordinates, problem.geometry, hoop=False)
    assert bad_q.unit == q.unit and len(bad_q.definitions) <= len(q.definitions)
    bad = mx.ManufacturedProblem(**{**vars(problem), "study": problem.study + "-no-hoop",
                                    "quantities": {"body_force": bad_q}})
    ex = write_all(bad, tmp_path)
    X, t = sample(problem)
    ref = problem.study_functions()["body_force"](X, t)
    assert relative_error(lambdified(problem, q)(X, t), ref) <= REL
    for fmt, f in formats_of(bad, ex, "body_force").items():
        assert relative_error(f(X, t), ref) > 1e-3, f"{fmt}: the dropped hoop terms went unseen"


def test_finite_strain_body_force_is_the_studys():
    """The finite-strain studies (u doubled) export their own problem."""
    problem = mx.manufactured_problem("mech-axi-q1-upper-finite")
    X, t = sample(problem)
    study = problem.study_functions()
    for name in ("u", "P", "body_force"):
        q = problem.quantities[name]
        assert relative_error(lambdified(problem, q)(X, t), study[name](X, t)) <= REL, name
    small = problem_of("mech-axi-q1-upper").quantities["u"]
    assert relative_error(lambdified(problem, small)(X, t),
                          lambdified(problem, problem.quantities["u"])(X, t) / 2) <= REL


def test_gaps_are_listed_in_every_format(tmp_path):
    assert not hasattr(mx, "BODY_FORCE_GAP")          # the body force is exported now
    problem = mx.manufactured_problem("solute-1d-p1-diffusive")
    gapped = mx.ManufacturedProblem(**{**vars(problem), "gaps": {"some_term": "why not"}})
    ex = write_all(gapped, tmp_path)
    assert ex["json"]["gaps"] == {"some_term": "why not"}
    assert ex["python"].GAPS == {"some_term": "why not"}
    assert "some_term: why not" in (tmp_path / f"{problem.stem}.h").read_text()


# ----------------------------------------------------------------- command line


def test_cli_list(capsys):
    assert main(["mms", "export", "--list"]) == 0
    out = capsys.readouterr().out
    for name in ("solute-1d-p1-diffusive", "fluid-axi-p1-space", "mech-axi-q1-upper",
                 "coupled-axi-q1-upper"):
        assert name in out
    assert "collagen-time-be" not in out


def test_cli_unknown_study_exits_2(capsys, tmp_path):
    assert main(["mms", "export", "no-such-study", "--out", str(tmp_path)]) == 2
    assert "unknown study 'no-such-study'" in capsys.readouterr().err
    assert main(["mms", "export", "collagen-time-be", "--out", str(tmp_path)]) == 2
    assert "not exportable" in capsys.readouterr().err
    assert not list(tmp_path.iterdir())


def test_cli_bad_out_exits_2(capsys, tmp_path):
    not_a_dir = tmp_path / "file.txt"
    not_a_dir.write_text("x")
    assert main(["mms", "export", "solute-1d-p1-diffusive", "--out", str(not_a_dir)]) == 2
    assert "--out" in capsys.readouterr().err
    assert main(["mms", "export", "solute-1d-p1-diffusive"]) == 2        # --out missing
    assert main(["mms", "export", "solute-1d-p1-diffusive", "--format", "xml",
                 "--out", str(tmp_path)]) == 2


def test_cli_writes_the_files(capsys, tmp_path):
    assert main(["mms", "export", "solute-1d-p1-diffusive", "--out", str(tmp_path)]) == 0
    record = json.loads((tmp_path / "solute_1d_p1_diffusive.json").read_text())   # default
    assert record["study"] == "solute-1d-p1-diffusive" and "forcing" in record["quantities"]
    for fmt, files in (("python", ["solute_1d_p1_diffusive.py"]),
                       ("c", ["solute_1d_p1_diffusive.h", "solute_1d_p1_diffusive.c"])):
        assert main(["mms", "export", "solute-1d-p1-diffusive", "--format", fmt,
                     "--out", str(tmp_path)]) == 0
        for f in files:
            assert (tmp_path / f).is_file()
    assert "wrote" in capsys.readouterr().out
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".partial-")]


def test_every_solute_and_fluid_study_builds_its_export():
    """Every solute and fluid exporter builds its manufactured problem (the transitional
    studies' raised a KeyError before), each with its exact field and forcing."""
    built = 0
    for name, (family, build) in mx.exporters().items():
        if family in ("solute", "fluid"):
            problem = build()
            assert problem.study == name and "forcing" in problem.quantities, name
            built += 1
    assert built >= 40
