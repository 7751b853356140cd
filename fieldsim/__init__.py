"""Ground truth for the DIAS source-seeking experiments.

The chemical field (its models in ``fieldsim.models``: the paper's Gaussian
densities by default), keyed measurement noise, source detection and scenarios
(the paper's sets, our hard ones and seeded random ones). It depends only on numpy
and the standard library so every other package can trust it as the reference.
"""

from fieldsim.detector import detect
from fieldsim.generate import random_scenario
from fieldsim.models.gaussian import GaussianField, Source
from fieldsim.noise import measurement_noise
from fieldsim.paper import HARD_SETS, PAPER_SETS, SETS, SWARM_SETS, n_trials, paper_trial
from fieldsim.scenario import Scenario, ScenarioError
from fieldsim.truth import GroundTruth

__all__ = [
    "HARD_SETS",
    "PAPER_SETS",
    "SETS",
    "SWARM_SETS",
    "GaussianField",
    "GroundTruth",
    "Scenario",
    "ScenarioError",
    "Source",
    "detect",
    "measurement_noise",
    "n_trials",
    "paper_trial",
    "random_scenario",
]
