"""acc_sumo: fixed-time CLF/ZCBF QP cruise controllers, their baselines and safe variants.

Public names::

    AccParams, AccModel           the paper's ACC model and parameters (models)
    simulate_acc                  numpy closed loop for one follower (simulate)
    acc_sumo.controllers          FxtCbfQp, NoSlackFxtQp, AmesCbfQp, GeneralFxtCbfQp
    acc_sumo.fxts                 fixed-time gains, bounds, closed forms, feasibility check
    acc_sumo.barriers             goal and safety functions with Lie derivatives

Importing the package has no side effects (SUMO is only started by acc_sumo.sumo).
"""

from .errors import AccSumoError, ConfigError, SimulationError, SolverError
from .models import AccModel, AccParams, GenericModel
from .simulate import simulate_acc

__all__ = [
    "AccModel",
    "AccParams",
    "AccSumoError",
    "ConfigError",
    "GenericModel",
    "SimulationError",
    "SolverError",
    "simulate_acc",
]

__version__ = "0.1.0"
