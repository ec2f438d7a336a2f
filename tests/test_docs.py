"""The documentation runs: every ```python block of README.md and docs/*.md, as written,
each in a fresh interpreter with an empty working directory.

Blocks fenced ```text, ```console or bare ``` are not run. ``docs/readings/`` holds the
register's entries (no code). A block that needs an earlier one would have to say so; none
does, so each block is run alone.
"""

from __future__ import annotations

import re
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
BLOCK_TIMEOUT = 60.0          # s; every block is meant to take well under 10 s
FENCE = re.compile(r"^```([\w+-]*)[ \t]*\n(.*?)^```[ \t]*$", re.DOTALL | re.MULTILINE)


@dataclass(frozen=True)
class Block:
    """One fenced code block: its file, first line of code (1-based) and text."""

    path: Path
    line: int
    code: str

    def __str__(self) -> str:
        try:
            name = self.path.relative_to(ROOT)
        except ValueError:
            name = self.path
        return f"{name}:{self.line}"


def python_blocks(path: Path) -> list[Block]:
    """The ```python blocks of a Markdown file, in order (other fences are skipped)."""
    text = path.read_text()
    return [Block(path, text.count("\n", 0, m.start(2)) + 1, m.group(2))
            for m in FENCE.finditer(text) if m.group(1) == "python"]


def run_block(block: Block, cwd: Path, timeout: float = BLOCK_TIMEOUT) -> str | None:
    """Run ``block`` in a fresh interpreter in ``cwd``; None if it exits 0, else the
    failure (the file and line of the block, the exit code and the end of stderr)."""
    try:
        out = subprocess.run([sys.executable, "-c", block.code], cwd=cwd, capture_output=True,
                             text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return f"{block}: did not finish in {timeout:.0f} s"
    if out.returncode == 0:
        return None
    tail = "\n".join(out.stderr.strip().splitlines()[-6:])
    return f"{block}: exit code {out.returncode}\n{tail}"


ALL_BLOCKS = [b for path in DOCS for b in python_blocks(path)]


def test_the_documentation_has_examples():
    files = {b.path.name for b in ALL_BLOCKS}
    assert "README.md" in files
    for name in ("api-fluid.md", "api-solute.md", "api-mechanics.md", "api-coupled.md"):
        assert name in files, f"docs/{name} has no ```python example"


@pytest.mark.parametrize("block", ALL_BLOCKS, ids=str)
def test_block_runs_as_written(block, tmp_path):
    failure = run_block(block, tmp_path)
    assert failure is None, failure


# negative controls: the runner reports what fails, and only ```python blocks are run


def test_runner_reports_a_broken_block_with_its_line(tmp_path):
    doc = tmp_path / "broken.md"
    doc.write_text("# A guide\n\n```python\nimport numpy as np\nprint(undefined_name)\n```\n")
    (block,) = python_blocks(doc)
    assert block.line == 4
    work = tmp_path / "work"
    work.mkdir()
    failure = run_block(block, work)
    assert failure is not None and "broken.md:4" in failure and "NameError" in failure


def test_runner_reports_a_missing_import(tmp_path):
    doc = tmp_path / "stale.md"
    doc.write_text("```python\nfrom reference.mechanics import NoSuchName\n```\n")
    failure = run_block(python_blocks(doc)[0], tmp_path)
    assert failure is not None and "ImportError" in failure


def test_only_python_fences_are_collected(tmp_path):
    doc = tmp_path / "mixed.md"
    doc.write_text("```text\nnot code\n```\n\n```console\n$ growthref --version\n```\n\n"
                   "```\nbare\n```\n\n```python\nx = 1\n```\n\n```python\ny = 2\n```\n")
    assert [b.code for b in python_blocks(doc)] == ["x = 1\n", "y = 2\n"]


def test_each_block_runs_in_a_fresh_process_and_an_empty_directory(tmp_path):
    doc = tmp_path / "state.md"
    doc.write_text("```python\nimport os\nassert os.listdir('.') == []\n"
                   "open('left.txt', 'w').write('x')\nshared = 1\n```\n\n"
                   "```python\nprint(shared)\n```\n")
    first, second = python_blocks(doc)
    a, b = tmp_path / "a", tmp_path / "b"
    a.mkdir()
    b.mkdir()
    assert run_block(first, a) is None
    assert run_block(first, a) is not None            # the directory is no longer empty
    assert "NameError" in run_block(second, b)        # nothing carries over between blocks


# ----------------------------------------------------------------------------- wording
# The documentation and the code speak of the project only: no issue numbers, no roles of
# the people who wrote it, no notes or paths outside the repository. Each pattern with
# what it catches; the paper itself is cited by title, authors and equation labels.
PROCESS_WORDING = [
    (re.compile(r"(?i)\bissues? #?\d|\bthe issue\b|\bissue's\b"), "an issue of a tracker"),
    (re.compile(r"(?i)\bhelpers?\b"), "a role ('helper')"),
    (re.compile(r"(?i)\bthe lead\b"), "a role ('the lead')"),
    (re.compile(r"\bOwner:|(?i:\bowner of item\b)"), "an owner of work"),
    (re.compile(r"(?i)\bthe brief\b"), "a brief"),
    (re.compile(r"(?i)\btransport half\b(?! of a split)"), "a share of the work"),
    (re.compile(r"shared/(design|paper)/"), "a note or file outside the repository"),
    (re.compile(r"/work/"), "an absolute path outside the repository"),
    (re.compile(r"(?i)could not be read in full"), "what a person could not read"),
    (re.compile(r"(?i)\bscenes\.md\b|\bmeasured-facts\b"),
     "a design note outside the repository (state what it said, or cite a register entry "
     "or a file of docs/)"),
    (re.compile(r"(?<![\w/.-])verification\.md\b"),
     "a design note outside the repository (docs/verification.md is the project's)"),
    (re.compile(r"(?i)\baudit items?\b"), "an item of a review of the work"),
]
# words of the code, removed from a line before it is checked: 'helpers' as scikit-fem's
# module, in section comments and for small functions
CODE_WORDS = re.compile(r"skfem\.helpers|^\s*# -+ .*\bhelpers\b|\b(tensor|validation|order|"
                        r"Order-of-accuracy) helpers\b|\bhelpers of the tangent\b|"
                        r"\bEvery helper works on one tensor\b")
SCANNED = [ROOT / "README.md", ROOT / "setup.py", ROOT / "pyproject.toml",
           *sorted((ROOT / "docs").rglob("*.md")),
           *(p for d in ("reference", "verification", "mms", "tests")
             for ext in ("*.py", "*.md", "*.toml") for p in sorted((ROOT / d).rglob(ext))
             if "__pycache__" not in p.parts)]


def process_wording(path: Path, text: str | None = None) -> list[str]:
    """``file:line: what (the line)`` for every line of ``path`` with process wording."""
    text = path.read_text() if text is None else text
    try:
        name = path.relative_to(ROOT)
    except ValueError:
        name = path
    out = []
    for i, line in enumerate(text.splitlines(), 1):
        prose = CODE_WORDS.sub("", line)
        out += [f"{name}:{i}: {what}: {line.strip()}"
                for pattern, what in PROCESS_WORDING if pattern.search(prose)]
    return out


def test_docs_speak_of_the_project_only():
    assert len(SCANNED) > 100 and ROOT / "docs" / "interpretation.md" in SCANNED
    hits = [h for p in SCANNED if p != Path(__file__).resolve() for h in process_wording(p)]
    assert not hits, "process wording:\n" + "\n".join(hits)


@pytest.mark.parametrize("line", [
    "Issue 2 lists the pointwise laws", "the issue's bound for a coupled solver",
    "Owner: helper-3", "as the helper measured", "the lead asked for it",
    "left to the owner of item 14", "the brief stated the sign",
    "the transport half's statement", "from `shared/design/verification.md`",
    "the paper (`shared/paper/x.tex`)", 'PAPER = Path("/work/shared/paper/x.tex")',
    "the original paper could not be read in full here",
    'source = "choice: scenes.md 2.5, 1e-10 of the step\'s first residual"',
    "the range agrees with the oracle (scenes.md 3.5)", "(register N2, Scenes.md N2)",
    "tolerance can skip solves: measured-facts.md", "makes the scheme inexact, measured-facts",
    "Regimes (verification.md): diffusive", "# ------------------- audit item 10",
    "borderline: Audit items 12 and 14"])
def test_the_wording_check_flags_process_words(tmp_path, line):
    hits = process_wording(tmp_path / "x.md", f"text\n{line}\n")
    assert hits and hits[0].startswith(f"{tmp_path / 'x.md'}:2: "), hits


@pytest.mark.parametrize("line", [
    "from skfem.helpers import dot, grad", "# ----------------------------- validation helpers",
    '"""Small tensor helpers over batches."""', "The blocks of the transport half of a split",
    "owner: Any = importlib.import_module(name)", "the paper's label `(wlcmeq)`",
    "docs/interpretation.md", "see docs/verification.md for the records",
    "[docs/verification.md](docs/verification.md)", "note N2 of docs/paper-vs-ours.md",
    "def test_every_audit_item_has_an_entry():", "the initial audit of the paper"])
def test_the_wording_check_passes_words_of_the_code(tmp_path, line):
    assert process_wording(tmp_path / "x.py", line) == []


# ----------------------------------------------------------------------------- README
README_MAX_LINES = 140     # what it is, the quickstart, the commands, the layout, the links
LINK = re.compile(r"\[[^\]]*\]\(([^)#\s]+)(?:#[^)]*)?\)")


def test_readme_is_short_and_links_every_doc():
    text = (ROOT / "README.md").read_text()
    n = len(text.splitlines())
    assert n <= README_MAX_LINES, f"README.md has {n} lines (at most {README_MAX_LINES})"
    links = set(LINK.findall(text))
    missing = [f"docs/{p.name}" for p in sorted((ROOT / "docs").glob("*.md"))
               if f"docs/{p.name}" not in links]
    assert not missing, f"README.md does not link {missing}"
    # the equations: where the table lives and the command that prints it
    section = text[text.index("## Equations"):]
    section = section[:section.index("\n## ", 1)]
    assert "docs/equations.md" in LINK.findall(section) and "growthref equations" in section


def test_links_resolve():
    broken = []
    for path in DOCS + sorted((ROOT / "docs" / "readings").glob("*.md")):
        for target in LINK.findall(path.read_text()):
            if re.match(r"[a-z]+://", target):
                continue
            if not (path.parent / target).exists():
                broken.append(f"{path.relative_to(ROOT)}: {target}")
    assert not broken, "links to no file:\n" + "\n".join(broken)


# ----------------------------------------------------------------------------- signatures
# A backticked ``Name(args)`` in the prose shows a real signature: the names shown exist
# (a subsequence of the parameters, in order; keywords are parameters), and one written
# with a ``*`` or ``**`` marker and no ``...`` is the full signature (names, order, kinds
# and defaults). Bare names resolve in the modules a document is about.
NAMESPACES = {
    "api-coupled.md": ("reference.coupling",),
    "api-mechanics.md": ("reference.mechanics", "reference.mechanics.kinematics",
                         "reference.mechanics.fbar", "reference.mechanics.assembly",
                         "reference.mechanics.solver"),
    "api-fluid.md": ("reference.transport.fluid", "reference.fem.spaces"),
    "api-solute.md": ("reference.transport.solute",),
    "verification.md": ("verification.convergence",),
    "interpretation.md": ("reference.kinematics", "reference.collagen", "reference.fluid",
                          "reference.fluxes", "reference.sources", "reference.mechanics",
                          "reference.mechanics.kinematics", "reference.transport.solute",
                          "reference.transport.fluid", "reference.coupling",
                          "reference.coupling.solvers", "verification.uniaxial",
                          "verification.solute_studies", "verification.mechanics_studies",
                          "verification.swelling_estimate"),
}
# the names a document gives an object (``problem.step``, ``so.march``) or an interface
# (a collagen law's ``first_piola``): what they stand for, "module:qualified.name"
ALIASES = {
    "api-coupled.md": {"problem": "reference.coupling:CoupledProblem",
                       "jacobian": "reference.coupling:CoupledProblem.jacobian"},
    "api-fluid.md": {"problem": "reference.transport.fluid:MassBalance",
                     "residual": "reference.transport.fluid:FluidStep.residual",
                     "jacobian": "reference.transport.fluid:FluidStep.jacobian"},
    "api-mechanics.md": {"first_piola": "reference.mechanics:WLCCollagen.first_piola",
                         "tangent": "reference.mechanics:WLCCollagen.tangent",
                         "model": "reference.mechanics:TissueModel",
                         "solver": "reference.mechanics.solver:MechanicsSolver",
                         "solve": "reference.mechanics.solver:MechanicsSolver.solve"},
    "api-solute.md": {"so": "reference.transport.solute:",
                      "problem": "reference.transport.solute:SoluteProblem",
                      "march": "reference.transport.solute:SoluteProblem.march",
                      "solve_steady": "reference.transport.solute:SoluteProblem.solve_steady"},
    "schemas.md": {"run_scene": "verification.paper_scenes:run_scene",
                   "export": "verification.mms_export:export"},
}
# shown in full although written without a * marker
FULL = {"QuadratureFields"}
SPAN = re.compile(r"(?<!`)`([A-Za-z_][\w.]*)\(((?:[^`])*)\)`(?!`)", re.DOTALL)
FENCED = re.compile(r"^```.*?^```[ \t]*$", re.DOTALL | re.MULTILINE)
MUST_CHECK = {"CoupledProblem", "Constraint", "Solute", "march", "solve_step", "TissueModel",
              "WLCCollagen", "QuadratureFields", "deformation_gradient",
              "element_stress_and_tangent", "MechanicsAssembler",
              "reference.transport.solute.SoluteProblem"}


def _resolve(name: str, doc: str):
    import importlib

    def attr(obj, parts):
        for p in parts:
            obj = getattr(obj, p)
        return obj
    parts = name.split(".")
    if parts[0] in ALIASES.get(doc, {}):
        module, qual = ALIASES[doc][parts[0]].split(":")
        return attr(importlib.import_module(module), [q for q in qual.split(".") if q]
                    + parts[1:])
    for module in NAMESPACES.get(doc, ()):
        try:
            return attr(importlib.import_module(module), parts)
        except AttributeError:
            pass
    for i in range(len(parts) - 1, 0, -1):               # a dotted name: module, then attrs
        try:
            mod = importlib.import_module(".".join(parts[:i]))
        except ImportError:
            continue
        try:
            return attr(mod, parts[i:])
        except AttributeError:
            return None
    return None


def _split_args(text: str) -> list[str]:
    out, depth, quote, cur = [], 0, None, ""
    for ch in text:
        if quote:
            quote = None if ch == quote else quote
        elif ch in "\"'":
            quote = ch
        elif ch in "([{":
            depth += 1
        elif ch in ")]}":
            depth -= 1
        elif ch == "," and depth == 0:
            out.append(cur.strip())
            cur = ""
            continue
        cur += ch
    return [a for a in [*out, cur.strip()] if a]


def signature_problems(shown: str, name: str, obj) -> list[str]:
    """What in ``name(shown)`` does not match ``inspect.signature(obj)`` (empty: it does)."""
    import ast
    import inspect

    params = list(inspect.signature(obj).parameters.values())
    if params and params[0].name in ("self", "cls") and not inspect.isclass(obj):
        params = params[1:]
    P = inspect.Parameter
    named = {p.name: p for p in params if p.kind not in (P.VAR_POSITIONAL, P.VAR_KEYWORD)}
    var_kw = any(p.kind is P.VAR_KEYWORD for p in params)
    args = _split_args(" ".join(shown.split()))
    full = "..." not in args and (name.split(".")[-1] in FULL or any(
        a == "*" or a.startswith("*") for a in args))
    problems, kw_only, order, shown_params = [], False, [], []
    for a in args:
        m = re.fullmatch(r"([A-Za-z_]\w*)\s*=(?!=)(.*)", a, re.DOTALL)
        if a == "...":
            continue
        if a == "*":
            kw_only = True
            continue
        if a.startswith("**") or a.startswith("*"):
            kind = P.VAR_KEYWORD if a.startswith("**") else P.VAR_POSITIONAL
            real = [p for p in params if p.kind is kind]
            if not real:
                problems.append(f"{a}: the signature has no {kind.description} parameter")
            shown_params.append((a.lstrip("*"), kind, None))
            kw_only = kw_only or kind is P.VAR_POSITIONAL
            continue
        if m:
            key, default = m.group(1), m.group(2).strip()
            if key not in named and not var_kw:
                problems.append(f"{key}=: no such parameter")
            elif key in named and named[key].kind is P.POSITIONAL_ONLY:
                problems.append(f"{key}=: positional-only")
            shown_params.append((key, P.KEYWORD_ONLY if kw_only else None, default))
        elif re.fullmatch(r"[A-Za-z_]\w*", a) and a not in ("True", "False", "None"):
            if a not in named:
                problems.append(f"{a}: no such parameter")
            else:
                order.append(a)
            shown_params.append((a, P.KEYWORD_ONLY if kw_only else None, None))
        # else: a literal value of a call example
    real_order = [p.name for p in params]      # positional names in order (keywords: any)
    if order != sorted(order, key=real_order.index) and not problems:
        problems.append(f"parameters shown out of order: {order} (real {real_order})")
    if full and not problems:
        real = [p for p in params]
        if [s[0] for s in shown_params] != [p.name for p in real]:
            problems.append(f"full signature shows {[s[0] for s in shown_params]}, the real "
                            f"one has {[p.name for p in real]}")
        else:
            for (n, kind, default), p in zip(shown_params, real, strict=True):
                if kind is P.KEYWORD_ONLY and p.kind is not P.KEYWORD_ONLY:
                    problems.append(f"{n}: shown keyword-only, is not")
                if kind is None and p.kind is P.KEYWORD_ONLY:
                    problems.append(f"{n}: keyword-only, shown before '*'")
                if p.kind in (P.VAR_POSITIONAL, P.VAR_KEYWORD):
                    continue
                if (default is None) != (p.default is P.empty):
                    problems.append(f"{n}: default shown {default!r}, real "
                                    f"{'none' if p.default is P.empty else repr(p.default)}")
                elif default is not None:
                    try:
                        value = ast.literal_eval(default)
                    except (ValueError, SyntaxError):
                        continue
                    if value != p.default:
                        problems.append(f"{n}: default shown {default}, real {p.default!r}")
    return problems


def shown_signatures(path: Path):
    """(line, name, args as shown, the object or None) for each ``Name(args)`` span."""
    text = FENCED.sub(lambda m: "\n" * m.group(0).count("\n"), path.read_text())
    for m in SPAN.finditer(text):
        yield (text.count("\n", 0, m.start()) + 1, m.group(1), m.group(2),
               _resolve(m.group(1), path.name))


def test_signatures_shown_are_real():
    checked, problems = set(), []
    for path in DOCS:
        for line, name, shown, obj in shown_signatures(path):
            if obj is None or not callable(obj):
                continue
            checked.add(name)
            for p in signature_problems(shown, name, obj):
                problems.append(f"{path.relative_to(ROOT)}:{line}: "
                                f"{name}({' '.join(shown.split())}): {p}")
    assert not problems, "signatures that are not the code's:\n" + "\n".join(problems)
    assert MUST_CHECK <= checked, f"not checked: {sorted(MUST_CHECK - checked)}"


def _f(a, b=1, *, c="x", d=None):
    """A signature for the controls below."""


@pytest.mark.parametrize("shown, ok", [
    ("a, b=1, *, c=\"x\", d=None", True),           # the full signature
    ("a, ...", True), ("a, c=...", True), ("c=", True), ("a, d=2", True),  # partial, a call
    ("a, b=1, *, c=\"x\"", False),                  # full, but d left out
    ("a, b=2, *, c=\"x\", d=None", False),          # a wrong default
    ("a, b=1, c=\"x\", d=None, *", False),          # c and d are keyword-only
    ("a, e=1", False), ("z, ...", False),          # no such parameter
    ("b, a", False),                                # out of order
])
def test_the_signature_check(shown, ok):
    assert (signature_problems(shown, "_f", _f) == []) is ok, signature_problems(shown, "_f", _f)
