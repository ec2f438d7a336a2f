"""Every ```python block of docs/api-coupled.md runs as written, in a fresh process and an
empty working directory, and prints what the guide says it prints."""

import pathlib
import re
import subprocess
import sys

DOC = pathlib.Path(__file__).resolve().parents[2] / "docs" / "api-coupled.md"


def blocks() -> list[str]:
    return re.findall(r"```python\n(.*?)```", DOC.read_text(), re.DOTALL)


def run_block(code: str, cwd) -> str:
    out = subprocess.run([sys.executable, "-c", code], cwd=cwd, capture_output=True,
                         text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    return out.stdout


def test_the_guide_has_a_runnable_example():
    assert len(blocks()) >= 1


def test_example_runs_and_conserves_mass(tmp_path):
    out = run_block(blocks()[0], tmp_path)
    assert "blocks: ('u', 'rho0_f', 'p', 'rho_s', 'rho0_c')" in out
    num = {k: float(v) for k, v in re.findall(r"^([a-z +]+) \(kg/rad\): ([-0-9.e+]+)",
                                              out, re.MULTILINE)}
    conv, prod = num["solute converted"], num["collagen produced"]
    assert conv > 0 and abs(prod - conv) < 1e-6 * conv      # what is consumed is produced
    outflow = num["fluid out through the bath"]
    assert outflow > 0 and abs(outflow + num["fluid change"]) < 1e-3 * outflow
    assert abs(num["fluid + collagen + solute change + outflow"]) < 1e-6 * conv
    gain = float(re.search(r"bulb centre: ([0-9.]+)", out).group(1))
    # the pointwise Michaelis-Menten ODE gives 0.04152 kg/m^3 (docs): within the 2 % the
    # guide states for projection and diffusion on this mesh
    assert abs(gain - 0.04152) < 0.02 * 0.04152, gain
    assert not list(tmp_path.iterdir())                      # it writes nothing
