"""The coupled problem of the paper: mechanics, fluid, solute and collagen on one block
state over the reference domain, and the solvers of a coupled step.

- :mod:`reference.coupling.state`: the block layout of the state vector;
- :mod:`reference.coupling.problem`: the coupled problem (residual, every block of the
  Jacobian, the fixed-stress transport step);
- :mod:`reference.coupling.species`: the solute (current concentration on Omega_0) and
  the reactions between the species;
- :mod:`reference.coupling.solvers`: staggered (the paper's split), monolithic Newton and
  accelerated (fixed-stress + Anderson) solvers of one step;
- :mod:`reference.coupling.march`: time stepping with dt cutting and checkpoints of the
  last converged state.
"""

from reference.coupling import problem, species  # noqa: E402  (the EQUATIONS below)

EQUATIONS = tuple(problem.EQUATIONS) + tuple(species.EQUATIONS)
