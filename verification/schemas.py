"""The JSON records the command line writes: one versioned schema each.

Every record carries ``"schema": "growthref.KIND/VERSION"``; :data:`SCHEMAS` holds the
JSON Schema (draft 2020-12) of each, :func:`validate` checks a record against its own
(``jsonschema``, in the test extra), and :func:`markdown` renders ``docs/schemas.md``
(a test keeps it current, another validates a record of every kind the CLI writes). A
version changes when a required key is removed or changes meaning; added keys keep it.
"""

from __future__ import annotations

NUM = {"type": "number"}
OBJ = {"type": "object"}
ARR = {"type": "array"}
STR = {"type": "string"}
BOOL = {"type": "boolean"}
PROVENANCE = {"type": "object", "required": ["version", "git_revision", "dependencies"],
              "description": "package version, the revision of the code that ran and its "
                             "dirty flag, dependency versions, parameters, mesh, solver "
                             "settings, readings in force"}


def _record(title: str, description: str, props: dict, required: list[str]) -> dict:
    return {"$schema": "https://json-schema.org/draft/2020-12/schema", "title": title,
            "description": description, "type": "object",
            "properties": {"schema": STR, **props}, "required": ["schema", *required]}


SCHEMAS = {
    "growthref.study/1": _record(
        "convergence study", "`growthref converge STUDY --json`",
        {"study": STR, "equation": STR,
         "levels": {"type": "array", "items": {
             "type": "object", "required": ["h", "dofs", "errors"],
             "properties": {"h": NUM, "dt": {"type": ["number", "null"]}, "dofs": NUM,
                            "errors": OBJ, "wall_s": NUM}},
             "description": "per refinement level: h (or dt), unknowns, error per norm"},
         "expected_order": OBJ, "observed_order": OBJ, "tolerance": OBJ, "finest_cap": OBJ,
         "refine": {"enum": ["h", "dt"]}, "passed": BOOL,
         "units": {"type": "object", "description": "the unit of `h` (m), `dt` (s) and "
                   "of each norm (the integrand's unit times the measure's square root, "
                   "e.g. `kg/m^3 · m^(1/2)`), and the measure of the integrals"},
         "provenance": {**PROVENANCE, "description": PROVENANCE["description"] + "; a "
                        "study's: `parameters` (its manufactured problem's data), "
                        "`discretisation` (geometry, order, the levels or steps, domain, "
                        "end time) and `solver` (with its tolerances)"}},
        ["study", "levels", "expected_order", "observed_order", "passed", "provenance"]),
    "growthref.studies/1": _record(
        "several studies", "`growthref converge --all|--only ... --json`",
        {"studies": {"type": "array", "items": {"$ref": "#/$defs/study"}},
         "passed": BOOL, "execution": OBJ, "provenance": PROVENANCE},
        ["studies", "passed", "execution", "provenance"]),
    "growthref.scene/1": _record(
        "scene run", "`DIR/summary.json` of `growthref run NAME|FILE.toml` (a time series)",
        {"scene": OBJ, "headline": OBJ, "units": OBJ, "outputs": OBJ,
         "steps": {"type": "array", "items": {"type": "object", "required": [
             "dt_s", "solver", "converged", "iterations", "residuals", "wall_s"]}},
         "history": {"type": "object", "required": ["t"]}, "bands": OBJ,
         "provenance": PROVENANCE},
        ["scene", "headline", "outputs", "steps", "history", "provenance"]),
    "growthref.scene-failure/1": _record(
        "failed scene run", "`DIR/failure.json` of a scene run that stopped (a step failed "
        "after every dt cut); the checkpoint holds the last converged state",
        {"message": STR, "failed_at_s": NUM, "last_converged_s": NUM, "culprit": OBJ,
         "scene": OBJ, "history": {"type": "object", "required": ["t"]}, "steps": ARR,
         "provenance": PROVENANCE},
        ["message", "failed_at_s", "last_converged_s", "history", "provenance"]),
    "growthref.scene-analysis/1": _record(
        "one-step scene analysis", "`DIR/summary.json` of a scene that runs itself "
        "(Table `resnorms`)",
        {"scene": OBJ, "result": OBJ, "text": ARR, "outputs": OBJ, "wall_s": NUM,
         "provenance": PROVENANCE},
        ["scene", "result", "outputs", "provenance"]),
    "growthref.compare/1": _record(
        "comparison", "`growthref compare ... --json`",
        {"agrees": BOOL, "against": STR, "reference": STR,
         "fields": {"type": "object", "additionalProperties": {
             "type": "object", "required": ["L2", "max", "where_max", "tolerance", "agrees"]}},
         "results": ARR, "observed_order": OBJ, "provenance": PROVENANCE},
        ["agrees", "against", "fields", "results", "provenance"]),
    "growthref.reference/1": _record(
        "shipped reference result", "`growthref reference NAME --json`",
        {"name": STR, "kind": {"enum": ["scene", "study"]}}, ["name", "kind"]),
    "growthref.crosscheck/1": _record(
        "FiPy cross-check", "`growthref crosscheck fipy --json`",
        {"records": {"type": "array", "items": {"type": "object", "required": [
            "case", "agreement", "tolerance", "passed"]}}, "provenance": PROVENANCE},
        ["records", "provenance"]),
    "growthref.uniaxial/1": _record(
        "uniaxial tension scene", "`growthref run uniaxial --json`",
        {"scene": STR, "passed": BOOL, "max_relative_difference": NUM, "growth": OBJ,
         "results": ARR, "provenance": PROVENANCE},
        ["scene", "passed", "results", "provenance"]),
    "growthref.confined/1": _record(
        "confined compression", "`DIR/summary.json` of `growthref run confined-compression`",
        {"scene": STR, "passed": BOOL, "parameters": {"type": "object", "required": [
            "load", "height", "permeability", "aggregate_modulus"]},
         "history": {"type": "object", "required": ["t", "top_displacement"]},
         "provenance": PROVENANCE},
        ["scene", "passed", "parameters", "history", "provenance"]),
    "growthref.mms-export/1": _record(
        "exported manufactured problem", "`growthref mms export STUDY --format json`",
        {"study": STR, "family": STR}, ["study"]),
}
SCHEMAS["growthref.studies/1"]["$defs"] = {"study": SCHEMAS["growthref.study/1"]}


def tagged(kind: str, record: dict) -> dict:
    """``record`` with its schema key first (``kind`` must be one of :data:`SCHEMAS`)."""
    if kind not in SCHEMAS:
        raise ValueError(f"unknown record schema {kind!r}")
    return {"schema": kind, **{k: v for k, v in record.items() if k != "schema"}}


def validate(record: dict) -> None:
    """Raise ``jsonschema.ValidationError`` (or ValueError for a missing/unknown schema
    key) unless ``record`` meets its schema."""
    import jsonschema

    kind = record.get("schema") if isinstance(record, dict) else None
    if kind not in SCHEMAS:
        raise ValueError(f"record has no known 'schema' key (got {kind!r}); known: "
                         f"{sorted(SCHEMAS)}")
    jsonschema.validate(record, SCHEMAS[kind])


MEANING = {
    "schema": "this record's kind and version",
    "study": "the study's name (`growthref converge --list`)",
    "equation": "the paper's label of the equation the study verifies",
    "expected_order": "norm -> the order asserted", "observed_order": "norm -> the fitted order",
    "tolerance": "norm -> the allowed abs(observed - expected)",
    "finest_cap": "norm -> the cap on the finest level's error",
    "refine": "what is refined: the mesh (h) or the time step (dt)",
    "passed": "whether every criterion was met", "scene": "the scene (as resolved: "
    "every value with its unit and source, the overrides) or its name",
    "headline": "the headline quantities (SI units; extremes with their locations)",
    "units": "units of the fields and the history", "outputs": "the files written",
    "steps": "per step: dt, solver, iterations, residuals, wall time, cuts",
    "history": "time series of the scalar outputs, `t` in s",
    "bands": "with --convergence: the refinement triple and GCI band of every scalar",
    "result": "the analysis' result", "text": "the summary lines printed",
    "agrees": "whether every field of every result agrees",
    "against": "the reference (a study or crosscheck:CASE)",
    "reference": "what the reference is", "message": "what failed, where and why",
    "failed_at_s": "the time the failed step was to reach",
    "last_converged_s": "the last converged time (the checkpoint's)",
    "culprit": "the field and element named by the solver, its residual history", "results": "per compared file: its fields' norms",
    "fields": "field -> L2, max, where_max (coordinates, then t), tolerance (incl. our "
              "band), agrees", "studies": "the study records, in the order asked",
    "execution": "serial or dask (scheduler, workers, wall time)",
    "name": "the reference result's name", "kind": "scene or study",
    "records": "per case and scheme", "growth": "grown / ungrown force ratios",
    "max_relative_difference": "FE against the semi-analytic curve",
    "parameters": "load (Pa), height (m), permeability (m^4/(N s)), aggregate modulus (Pa)",
    "family": "transport, mechanics or coupled", "wall_s": "wall time, s",
    "provenance": PROVENANCE["description"],
}


def markdown() -> str:
    lines = ["# The JSON records", "",
             "Generated from `verification/schemas.py` (the test suite checks that this page "
             "is current and validates a record of every kind the command line writes). "
             "Every record has a key `schema`, `growthref.KIND/VERSION`; a version changes "
             "when a required key is removed or changes meaning, added keys keep it. "
             "Units are SI unless a key says otherwise.", ""]
    for kind, s in SCHEMAS.items():
        lines += [f"## `{kind}`: {s['title']}", "", f"Written by {s['description']}.", "",
                  "| key | required | type | meaning |", "|---|---|---|---|"]
        for key, p in s["properties"].items():
            typ = p.get("type") or ("one of " + ", ".join(map(str, p["enum"]))
                                    if "enum" in p else "see `$defs`")
            typ = " or ".join(typ) if isinstance(typ, list) else typ
            sub = p.get("required") or (p.get("items", {}) or {}).get("required")
            meaning = p.get("description", MEANING.get(key, ""))
            if sub:
                meaning = (meaning + "; " if meaning else "") + "with keys " + ", ".join(
                    f"`{k}`" for k in sub)
            lines.append(f"| `{key}` | {'yes' if key in s['required'] else ''} | {typ} | "
                         f"{meaning} |")
        lines.append("")
    lines += ["## Python entry points", "",
              "What an outside program may call, with the same stability promise as the "
              "records (a change that breaks a call changes the version of the package's "
              "minor number):", "",
              "| entry point | what |", "|---|---|",
              "| `verification.convergence.load_studies()` | the studies by name; "
              "`.run(quick)` returns a `StudyResult` (`.to_json()` is `growthref.study/1`) |",
              "| `verification.paper_scenes.load_scene(name_or_path, quick=, overrides=)`, "
              "`run_scene(scene, out_dir, resume=)` | scenes (`growthref.scene/1`) |",
              "| `verification.mms_export.manufactured_problem(study)`, `export(...)` | "
              "manufactured problems |",
              "| `verification.compare.read_result`, `reference`, `compare` | comparisons "
              "(`growthref.compare/1`) |",
              "| `verification.distributed.run_studies(names, quick, workers=, scheduler=)` | "
              "studies on dask.distributed |",
              "| `verification.reference_results.references()` | the shipped reference "
              "results |",
              "| `reference.coupling` (`CoupledProblem`, `march`, `solve_step`), "
              "`reference.mechanics`, `reference.transport` | the model itself "
              "(docs/api-*.md) |", ""]
    return "\n".join(lines)
