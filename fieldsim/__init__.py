"""Ground truth for the DIAS source-seeking experiments.

The chemical field (its models in ``fieldsim.models``: the paper's Gaussian
densities by default), keyed measurement noise, source detection and scenarios
(the paper's sets, our hard ones and seeded random ones).  The field, its noise and the
detector use numpy and the standard library only, so every other package can trust them
as the reference; scenarios take their map geometry from ``swarm.wire``.  The
``dias-fieldsim`` server (``fieldsim.service`` for the logic, ``fieldsim.zserver`` for
Zenoh) serves the field to robots over messages, so it imports ``swarm``; nothing here
imports ``agent`` or ``dias``.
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
