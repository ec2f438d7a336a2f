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
from reference.coupling.march import CoupledRun, CoupledStepError, march  # noqa: E402
from reference.coupling.problem import (Constraint, CoupledProblem,  # noqa: E402
                                        CoupledStateError, Load)
from reference.coupling.solvers import SOLVERS, solve_step  # noqa: E402
from reference.coupling.species import (FirstOrderFluid, MichaelisMenten, Solute,  # noqa: E402
                                        StrainEnergy)

EQUATIONS = tuple(problem.EQUATIONS) + tuple(species.EQUATIONS)

__all__ = ["Constraint", "CoupledProblem", "CoupledRun", "CoupledStateError",
           "CoupledStepError", "EQUATIONS", "FirstOrderFluid", "Load", "MichaelisMenten",
           "SOLVERS", "Solute", "StrainEnergy", "march", "solve_step"]
