"""Ground truth for the DIAS source-seeking experiments.

The chemical field, keyed measurement noise, source detection and scenarios
(the paper's set and seeded random ones). It depends only on numpy and the
standard library so every other package can trust it as the reference.
"""

from fieldsim.detector import detect
from fieldsim.field import GaussianField, Source
from fieldsim.generate import random_scenario
from fieldsim.noise import measurement_noise
from fieldsim.paper import PAPER_SETS, n_trials, paper_trial
from fieldsim.scenario import Scenario, ScenarioError
from fieldsim.server import FieldModel

__all__ = [
    "PAPER_SETS",
    "FieldModel",
    "GaussianField",
    "Scenario",
    "ScenarioError",
    "Source",
    "detect",
    "measurement_noise",
    "n_trials",
    "paper_trial",
    "random_scenario",
]
