"""floodjax models: the flooded ship (simplified and box), the Lagrangian builder and
reference systems."""

from .base import (
    AbstractFlowModel,
    AbstractMapModel,
    AbstractParams,
    Bound,
    ParamInfo,
    ValidityCheck,
    ValidityRange,
    param_field,
)
from .flooded_ship import (
    FloodedShip,
    FloodedShipLagrangian,
    FloodedShipParams,
    Equilibrium,
    default_params,
    provisional_params,
    static_equilibria,
)
from .box_ship import BoxShip, BoxShipParams, default_box_params
from .lagrangian import lagrangian_energy, lagrangian_vector_field, mass_matrix
from .reference import (
    DelayedLogistic,
    Duffing,
    DuffingParams,
    Henon,
    HenonParams,
    LinearOscillator,
    LinearOscillatorParams,
    Logistic,
    LogisticParams,
    Lorenz,
    LorenzParams,
)
from .roll import RollModel, RollParams, default_roll_params

#: models by the name used on the command line (``--model NAME``)
MODELS = {
    "flooded_ship": FloodedShip,
    "flooded_ship_lagrangian": FloodedShipLagrangian,
    "box_ship": BoxShip,
    "linear_oscillator": LinearOscillator,
    "duffing": Duffing,
    "lorenz": Lorenz,
    "henon": Henon,
    "logistic": Logistic,
    "delayed_logistic": DelayedLogistic,
    "roll": RollModel,
}


def get_model(name: str):
    """A model instance by its registry name (``ValueError`` naming the known ones)."""
    if name not in MODELS:
        raise ValueError(f"unknown model {name!r}; known models: {', '.join(sorted(MODELS))}")
    return MODELS[name]()
