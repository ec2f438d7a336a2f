"""Exported manufactured problems (``verification.mms_export``) against the studies.

For a transport (solute, fluid), a mechanics and a coupled study, the three collagen time
studies (an ODE in t) and the three cavitating fluid studies (Piecewise fields), the JSON
(srepr parsed back), the Python module and the C source (compiled with the machine's
``cc``, loaded with ctypes) are evaluated at seeded random points of the domain (and of
the time interval where the problem states one) and held against the study's own
numerical functions (where the study has one for the quantity) and against the registry's
sympy expression lambdified in-process, to 1e-12 relative (max |a - b| over the points and
components, divided by max |b|). The body force b0 = -DIV P of the mechanics
(axisymmetric and 3D) and coupled studies, a program of subexpressions, is held so against
the study's complex-step body_force. The five-field studies (Michaelis-Menten and the
strain-energy source): their solute, collagen and reaction quantities, the solute's
interface source (also on z = 1/2) and the body force, in every format (not in STUDIES,
for time); a wrong reaction is seen. The collagen export is held to the study's ODE
(d rho0_c/dt = source, rho0_c(0), rho0_c(t_end) the study's exact, the study's errors
recomputed from the exported functions); the cavitating exports at points within 1e-7 to
1e-3 of the switch s = 0 (random points would not see a switch moved by 1e-4). Negative
controls: one coefficient of a forcing times 1.1, the collagen source times 1.1, the
cavitating switch moved by 1e-4 or its branches swapped, and the body force without its
hoop terms (P_rR - P_thTh)/R, P_zR/R, are seen by every format. The command line:
``--list``, bad names, bad --out.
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


def tolerance(problem) -> float:
    """REL, scaled for the conditioning of the fluid stress kappa_f (J^* - 1): the
    manufactured J^* - 1 is the mismatch 0.1 x KAPPA_F_MMS / kappa_f (``_mismatch``), so a
    rounding of J^* is amplified kappa_f / KAPPA_F_MMS times more than in the default
    studies (5e4 at the paper's 1e9 Pa: measured 2.4e-11 on P, 1.3e-7 Pa of 5.6e3 Pa)."""
    from verification.mechanics_studies import KAPPA_F_MMS

    k = problem.parameters.get("kappa_f")
    return REL * max(1.0, (k.value if k is not None else 0.0) / KAPPA_F_MMS)
N_POINTS = 12
STUDIES = (
    "solute-axi-p1-tensor-advective",     # transport: solute, tensor D-bar
    "solute-1d-time-bdf2",                # transport: solute, time dependent
    "fluid-axi-p1-space",                 # transport: fluid, cavitation Piecewise
    "fluid-ref-1d-p1-space",              # transport: fluid, reference configuration
    "mech-axi-q1-upper",                  # mechanics (axisymmetric; 3D body force below)
    "mech-axi-q1-paper-kappa-growing",    # mechanics at the paper's kappa_f
    "coupled-axi-q1-upper-transient",     # coupled, time dependent
    "collagen-time-be",                   # collagen: an ODE in t, no coordinates
    "collagen-time-bdf2",
    "collagen-time-cn",
    "fluid-1d-p1-cavitating",             # fluid: Piecewise across the cavitation switch
    "fluid-1d-p2-cavitating",
    "fluid-axi-p1-cavitating",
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
    """Random points of the domain (off the axis r = 0; X of shape (0, n) for an ODE) and
    times in the problem's time interval, [0, 0.5] where it states none."""
    rng = np.random.default_rng(seed)
    lo = np.array([max(a, 0.05) if problem.geometry == "axisymmetric" and i == 0 else a
                   for i, (a, _) in enumerate(problem.bounds)], dtype=float)
    hi = np.array([b for _, b in problem.bounds], dtype=float)
    X = lo[:, None] + (hi - lo)[:, None] * rng.random((len(lo), N_POINTS))
    t0, t1 = problem.time_interval or (0.0, 0.5)
    t = t0 + (t1 - t0) * rng.random(N_POINTS)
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
            assert relative_error(mine, theirs) <= tolerance(problem), f"{problem.study} {name}"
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
        assert relative_error(got, ref) <= tolerance(problem), f"{problem.study}: python {name}"
    imported = {n.names[0].name.split(".")[0] for n in ast.walk(ast.parse(
        (exported["c_path"].with_suffix(".py")).read_text())) if isinstance(n, ast.Import)}
    assert imported == {"numpy"}, "the Python export may import numpy only"


def test_json_export_matches_the_study(exported):
    problem, (X, t), record = exported["problem"], exported["points"], exported["json"]
    assert record["schema"] == mx.SCHEMA and record["study"] == problem.study
    assert set(record["quantities"]) == set(problem.quantities)
    for name, ref in references(exported).items():
        for form in ("srepr", "infix"):
            assert relative_error(json_function(record, name, form)(X, t),
                                  ref) <= tolerance(problem), \
                f"{problem.study}: json {form} {name}"
        assert record["quantities"][name]["unit"]


@pytest.mark.skipif(CC is None, reason="no C compiler `cc` on this machine")
def test_c_export_compiles_and_matches_the_study(exported):
    problem, (X, t) = exported["problem"], exported["points"]
    lib = compile_c(exported["c_path"])
    for name, ref in references(exported).items():
        assert relative_error(c_function(lib, problem, name)(X, t),
                              ref) <= tolerance(problem), \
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
    assert families == {"solute", "fluid", "mechanics", "coupled", "collagen"}
    # the two families once not exportable are exported, and held to their studies above
    for name in ("collagen-time-be", "collagen-time-bdf2", "collagen-time-cn",
                 "fluid-1d-p1-cavitating", "fluid-1d-p2-cavitating", "fluid-axi-p1-cavitating"):
        assert name in table and name in STUDIES, name


def formats_of(problem, ex, name, lib=None):
    """quantity ``name`` of the exports ``ex`` of ``problem``, by format: f(X, t) (``lib``:
    the C source already compiled)."""
    out = {"python": lambda X, t: getattr(ex["python"], name)(*X, t),
           "json srepr": json_function(ex["json"], name),
           "json infix": json_function(ex["json"], name, "infix")}
    if CC is not None:
        out["c"] = c_function(lib or compile_c(ex["c_path"]), problem, name)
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


# ----------------------------------------------------------------- the five-field studies

# Not in STUDIES, as coupled-axi-q1-upper-species never was (the full fixture costs ~30 s
# per study: the whole coupled problem in four tests): their mechanics and fluid quantities
# are those of coupled-axi-q1-upper-transient's code path (held above); here the quantities
# the solute, the collagen and the reaction add, and the body force (it sees the growing
# collagen), in every format.
SPECIES = ("coupled-axi-q1-upper-species", "coupled-axi-q1-upper-strain-energy")
SPECIES_QUANTITIES = ("rho_s", "grad_rho_s", "rho0_c", "grad_rho0_c", "solute_flux",
                      "solute_source", "collagen_source", "solute_forcing",
                      "collagen_forcing", "advective_factor", "interface_source",
                      "solute_interface_source", "body_force")
REACTION_UNITS = {
    "coupled-axi-q1-upper-species": {"rho_cell": "kg/m^3", "k_max": "1/s",
                                     "rho_s_m": "kg/m^3"},
    "coupled-axi-q1-upper-strain-energy": {"k_psi": "kg s/m^5", "psi_F_star": "J/kg",
                                           "m": "1"},
}


def interface_points(n: int = N_POINTS, seed: int = 7):
    """Points on the interface z = 1/2 (s = 0), r in [0.5, 1.5], t in [0, 0.5]."""
    rng = np.random.default_rng(seed)
    return np.stack([0.5 + rng.random(n), np.full(n, 0.5)]), 0.5 * rng.random(n)


@pytest.mark.parametrize("name", SPECIES)
def test_species_exports_in_every_format(name, tmp_path):
    """The solute, collagen and reaction quantities of the five-field studies, in every
    format, against the study's functions (the collagen source Pi^c = the case's
    collagen_source, Pi^s = -Pi^c, the solute's interface source = advective_factor x
    f_Gamma, what interface_supply integrates), at random points and on the interface
    z = 1/2; no gap is left; the reaction's constants are the case's, with their units."""
    from verification import coupled_species_studies as css

    full = problem_of(name)
    assert full.gaps == {} and full.family == "coupled"
    strain = name.endswith("strain-energy")
    spc = css.strain_energy_case() if strain else css.species_case()
    units = REACTION_UNITS[name]
    for k, unit in units.items():
        assert full.parameters[k].unit == unit and full.parameters[k].value == spc.params[k]
    assert not set(REACTION_UNITS[SPECIES[strain - 1]]) & set(full.parameters)   # the other's
    assert full.parameters["growth_rate"].value == spc.params["growth_rate"]
    keep = SPECIES_QUANTITIES + (("psi_F",) if strain else ())
    problem = mx.ManufacturedProblem(**{**vars(full), "quantities": {
        k: full.quantities[k] for k in keep}})
    ex = write_all(problem, tmp_path)
    lib = compile_c(ex["c_path"]) if CC is not None else None
    study = problem.study_functions()
    assert set(keep) - set(study) <= {"solute_flux", "psi_F"}
    on_interface = ("interface_source", "solute_interface_source")   # where they act
    for q in keep:
        fmts = formats_of(problem, ex, q, lib)
        for X, t in (sample(problem),) + ((interface_points(),) if q in on_interface else ()):
            mine = lambdified(problem, problem.quantities[q])(X, t)
            ref = (np.asarray(study[q](X, t), float).reshape(mine.shape) if q in study
                   else mine)
            assert relative_error(mine, ref) <= REL, f"{name} {q}"
            for fmt, f in fmts.items():
                assert relative_error(f(X, t), ref) <= REL, f"{name} {fmt} {q}"
    # the exported reaction is the law: Pi^s = -Pi^c; (strainsrc) from the exported psi_F
    mod = ex["python"]
    X, t = sample(problem)
    Pi_c = mod.collagen_source(*X, t)
    assert relative_error(mod.solute_source(*X, t), -Pi_c) <= REL
    if strain:
        r = spc.reaction
        ratio = mod.rho0_c(*X, t) / lambdified(full, full.quantities["rho0_c_ini"])(X, t)
        law = r.k_psi * (ratio ** (-r.m) * mod.psi_F(*X, t) - r.psi_F_star)
        assert relative_error(law, Pi_c) <= REL


def test_negative_control_a_wrong_reaction_is_seen():
    """The strain-energy case exported with k_psi or psi_F* 10 % off, or with the
    Michaelis-Menten reaction (the constants once hard-coded), disagrees with the study's
    collagen source; the right one agrees."""
    import dataclasses

    from mms.coupled_species import MichaelisMentenMMS
    from verification import coupled_species_studies as css

    spc = css.strain_energy_case()
    problem = problem_of("coupled-axi-q1-upper-strain-energy")
    X, t = sample(problem)
    ref = spc.collagen_source(X, t)
    r = spc.reaction

    def exported(reaction):
        q = mx._species_quantities(dataclasses.replace(spc, reaction=reaction),
                                   problem.coordinates, problem.time, problem.geometry)
        return lambdified(problem, q["collagen_source"])(X, t)

    assert relative_error(exported(r), ref) <= REL
    for bad in (dataclasses.replace(r, k_psi=1.1 * r.k_psi),
                dataclasses.replace(r, psi_F_star=1.1 * r.psi_F_star),
                MichaelisMentenMMS()):
        assert relative_error(exported(bad), ref) > 1e-2, bad


def test_gaps_are_listed_in_every_format(tmp_path):
    assert not hasattr(mx, "BODY_FORCE_GAP")          # the body force is exported now
    problem = mx.manufactured_problem("solute-1d-p1-diffusive")
    gapped = mx.ManufacturedProblem(**{**vars(problem), "gaps": {"some_term": "why not"}})
    ex = write_all(gapped, tmp_path)
    assert ex["json"]["gaps"] == {"some_term": "why not"}
    assert ex["python"].GAPS == {"some_term": "why not"}
    assert "some_term: why not" in (tmp_path / f"{problem.stem}.h").read_text()


# ----------------------------------------------------------------- collagen (an ODE in t)


@pytest.mark.parametrize("scheme", ["be", "bdf2", "cn"])
def test_collagen_export_is_the_studys_ode(scheme, tmp_path):
    """The exported ODE is the study's: rho0_c(0) = rho0_c_ini, d rho0_c/dt = source (the
    sympy derivative of the exported rho0_c), rho0_c(t_end) the study's exact; and the
    study's errors are recomputed, to 1e-8 relative, by integrate_collagen fed the
    exported Python source and held to the exported rho0_c at t_end."""
    from reference.transport.collagen import integrate_collagen
    from verification import fluid_studies as fs

    study = f"collagen-time-{scheme}"
    problem = problem_of(study)
    assert problem.coordinates == () and problem.family == "collagen"
    t_end = problem.parameters["t_end"].value
    assert problem.time_interval == (0.0, t_end) == (0.0, 20.0)
    mod = write_all(problem, tmp_path)["python"]
    case = fs.collagen_time_case("first_order")
    c0 = case.rho0_c_ini
    assert relative_error(mod.rho0_c(0.0), np.full(3, c0)) <= REL
    exact = c0 + case.amplitudes * case.exact_gain(t_end)         # the study's
    assert relative_error(mod.rho0_c(t_end), exact) <= REL
    _, ts = sample(problem)
    rate = sp.lambdify([problem.time], [sp.diff(c, problem.time)
                                        for c in problem.quantities["rho0_c"].components])
    assert relative_error(np.array(rate(ts)), mod.source(ts)) <= REL
    dts = fs.COLLAGEN_TIME_DTS["quick"]
    result = fs.collagen_time_study(scheme, dts, study=study)
    for dt, level in zip(dts, result.levels):
        times = np.linspace(0.0, t_end, round(t_end / dt) + 1)
        out = integrate_collagen(mod.rho0_c(0.0), mod.source, times, scheme=scheme)[-1]
        gain = mod.rho0_c(t_end) - mod.rho0_c(0.0)
        err = float(np.max(np.abs(out - mod.rho0_c(t_end)) / np.abs(gain)))
        assert abs(err - level.errors["max"]) <= 1e-8 * level.errors["max"], (dt, err, level)


def test_collagen_michaelis_menten_case_exports_too():
    """The other law of collagen_time_case (tests/transport/test_collagen_time.py's) is
    exported by the same code and agrees with its numerical functions."""
    problem = mx._collagen("collagen-time-be", "be", law="michaelis_menten")
    assert set(problem.quantities) == {"rho0_c", "source", "rho_s"}
    X, t = sample(problem)
    study = problem.study_functions()
    for name, q in problem.quantities.items():
        assert relative_error(lambdified(problem, q)(X, t), study[name](X, t)) <= REL, name


def test_negative_control_collagen_source_ten_percent_off_is_seen(tmp_path):
    """The collagen source times 1.1, exported in every format, is seen (a relative
    disagreement of 0.1) against the study's own source; rho0_c still agrees."""
    problem = problem_of("collagen-time-be")
    q = problem.quantities["source"]
    bad_q = mx._q([c * sp.Rational(11, 10) for c in q.components], q.unit, q.description)
    bad = mx.ManufacturedProblem(**{**vars(problem), "study": problem.study + "-perturbed",
                                    "quantities": {**problem.quantities, "source": bad_q}})
    ex = write_all(bad, tmp_path)
    lib = compile_c(ex["c_path"]) if CC is not None else None
    X, t = sample(problem)
    study = problem.study_functions()
    ref = study["source"](X, t)
    for fmt, f in formats_of(bad, ex, "source", lib).items():
        assert abs(relative_error(f(X, t), ref) - 0.1) < 1e-9, f"{fmt}: the 10 % went unseen"
    for fmt, f in formats_of(bad, ex, "rho0_c", lib).items():
        assert relative_error(f(X, t), study["rho0_c"](X, t)) <= REL, fmt


# ----------------------------------------------------------------- cavitating (Piecewise)

CAVITATING = ("fluid-1d-p1-cavitating", "fluid-1d-p2-cavitating", "fluid-axi-p1-cavitating")


def switch_points(problem, distances):
    """Points at s = +d and s = -d for each d (s the level set), in the domain; t = 0."""
    s = np.concatenate([distances, -np.asarray(distances)])
    if problem.geometry == "1d":
        X = (0.43 + s)[None, :]
    else:                                   # (r^2 + z)/2 - 0.43 = s, r in [0.1, 0.9]
        r = np.linspace(0.1, 0.9, s.size)
        X = np.stack([r, 0.86 + 2 * s - r**2])
    return X, np.zeros(s.size)


@pytest.mark.parametrize("name", CAVITATING)
def test_cavitating_export_at_the_switch(name, tmp_path):
    """At points within 1e-7 to 1e-3 of the switch, on both sides, every exported quantity
    the study has a function for agrees with it in every format (the branch chosen on
    each side is the study's); rho^f jumps by the exported cavitation_jump there while h
    and the flux vanish (continuous: no interface term); the generic random points
    sample both branches."""
    problem = problem_of(name)
    assert isinstance(problem.quantities["u"].expr, sp.Piecewise)
    X, t = switch_points(problem, np.geomspace(1e-7, 1e-3, 8))
    ex = write_all(problem, tmp_path)
    lib = compile_c(ex["c_path"]) if CC is not None else None
    study = problem.study_functions()
    for qname in sorted(set(study) & set(problem.quantities)):
        ref = np.asarray(study[qname](X, t), float)
        for fmt, f in formats_of(problem, ex, qname, lib).items():
            got = f(X, t)
            assert relative_error(got, ref.reshape(got.shape)) <= REL, f"{name} {fmt} {qname}"
    mod, n = ex["python"], X.shape[1] // 2
    assert relative_error(mod.level_set(*X, t), np.concatenate(
        [np.geomspace(1e-7, 1e-3, 8), -np.geomspace(1e-7, 1e-3, 8)])) <= 1e-9
    jump = problem.parameters["cavitation_jump"].value
    u = mod.u(*X, t)
    assert jump == 0.05 and abs(u[0] - u[n] - jump) < 1e-12           # s = +-1e-7
    for q in ("h", "flux"):
        assert np.max(np.abs(getattr(mod, q)(*X[:, [0, n]], t[[0, n]]))) < 1e-12, q
    s = mod.level_set(*sample(problem)[0], 0.0)
    assert (s > 0).sum() >= 3 and (s < 0).sum() >= 3, "random points on one side only"


@pytest.mark.parametrize("name", ["fluid-1d-p1-cavitating", "fluid-axi-p1-cavitating"])
def test_negative_control_switch_moved_is_seen_at_the_switch(name, tmp_path):
    """The switch moved by 1e-4 (s >= 1e-4), exported in every format: the random points
    of the generic tests do not see it (none falls in the band), the points at the
    switch do, in every format."""
    problem = problem_of(name)
    cond = problem.quantities["u"].expr.args[0][1]
    level = problem.quantities["level_set"].expr
    moved = sp.Piecewise((1, level >= sp.Rational(1, 10000)), (0, True)).args[0][1]
    assert moved != cond
    quantities = {k: mx.Quantity(q.expr.xreplace({cond: moved}), q.unit, q.description)
                  for k, q in problem.quantities.items()}
    assert quantities["u"].expr != problem.quantities["u"].expr
    bad = mx.ManufacturedProblem(**{**vars(problem), "study": problem.study + "-moved",
                                    "quantities": quantities})
    ex = write_all(bad, tmp_path)
    lib = compile_c(ex["c_path"]) if CC is not None else None
    study = problem.study_functions()
    Xr, tr = sample(problem)
    Xs, ts = switch_points(problem, np.geomspace(1e-7, 1e-3, 8))
    for fmt, f in formats_of(bad, ex, "u", lib).items():
        assert relative_error(f(Xr, tr), study["u"](Xr, tr)) <= REL, fmt     # unseen there
        assert relative_error(f(Xs, ts), study["u"](Xs, ts)) > 1e-2, f"{fmt}: moved unseen"


# ----------------------------------------------------------------- command line


def test_cli_list(capsys):
    assert main(["mms", "export", "--list"]) == 0
    out = capsys.readouterr().out
    for name in ("solute-1d-p1-diffusive", "fluid-axi-p1-space", "mech-axi-q1-upper",
                 "coupled-axi-q1-upper", "collagen-time-be", "fluid-1d-p1-cavitating"):
        assert name in out


def test_cli_unknown_study_exits_2(capsys, tmp_path, monkeypatch):
    assert main(["mms", "export", "no-such-study", "--out", str(tmp_path)]) == 2
    assert "unknown study 'no-such-study'" in capsys.readouterr().err
    # every study is exportable today: a study named in NOT_EXPORTABLE exits 2 with its reason
    monkeypatch.setitem(mx.NOT_EXPORTABLE, "some-study", "no sympy form")
    assert main(["mms", "export", "some-study", "--out", str(tmp_path)]) == 2
    assert "not exportable: no sympy form" in capsys.readouterr().err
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
