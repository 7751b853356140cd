"""Property-based tests (hypothesis): no input to a parser or decoder yields a traceback.

Each parser either returns a value or raises its one documented error, whose message is one
line; what it accepts then works.
"""

from __future__ import annotations

import json
import os

import msgpack
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from agent.cli_args import make_settings
from agent.params import tunables
from agent.policies import make_policy
from agent.process import build_parser
from agent.settings import Settings
from dias.sim import simulate
from fieldsim import paper_trial
from fieldsim.scenario import Scenario, ScenarioError, load_json
from swarm.cliutil import UsageError
from swarm.wire.codec import decode
from swarm.wire.geometry import Bounds
from swarm.wire.messages import SCHEMAS, InvalidMessage

SCENARIO = paper_trial("paper3", 0)
NAMES = sorted(set(tunables(Settings())) | set(tunables(make_policy("dias", None, []))))
AWKWARD = ["nan", "inf", "-inf", "1e400", "-1e400", "0", "-1", "1e-320", "true", "2,0.5", "1,2,3"]
VALUES = st.one_of(
    st.sampled_from(AWKWARD),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.integers(min_value=-(10**30), max_value=10**30).map(str),
    st.text(max_size=12),
)
EXAMPLES = int(os.environ.get("DIAS_HYPOTHESIS_EXAMPLES", "60"))
QUICK = settings(
    max_examples=EXAMPLES,
    deadline=None,
    derandomize=EXAMPLES == 60,  # the default run draws the same examples every time
    database=None,
    suppress_health_check=[HealthCheck.too_slow],
)
"""``DIAS_HYPOTHESIS_EXAMPLES=1000 pytest tests/test_system/test_properties.py`` searches
further, with fresh random examples."""


@QUICK
@given(name=st.sampled_from(NAMES), value=VALUES)
def test_a_param_is_refused_in_one_line_or_runs(name: str, value: str) -> None:
    args = build_parser().parse_args(["--id", "0", "--run", "r", "-p", f"{name}={value}"])
    try:
        robot, params = make_settings(args, SCENARIO)
    except UsageError as e:
        assert "\n" not in str(e) and str(e)
        return
    # accepted: two iterations of the swarm run without an error
    result = simulate(SCENARIO, settings=robot, params=params, max_iters=2)
    assert result["iterations_run"] == 2


JSON = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(min_value=-(10**400), max_value=10**400)
    | st.floats(allow_nan=True, allow_infinity=True)
    | st.text(max_size=8),
    lambda children: (
        st.lists(children, max_size=4) | st.dictionaries(st.text(max_size=8), children, max_size=4)
    ),
    max_leaves=20,
)
KEYS = ["map", "noise_std", "found_radius", "model", "sources", "robot_starts", "name"]


@QUICK
@given(changes=st.dictionaries(st.sampled_from(KEYS), JSON, max_size=3))
def test_a_scenario_is_refused_in_one_line_or_valid(changes: dict) -> None:
    data = {**SCENARIO.to_dict(), **changes}
    try:
        scenario = Scenario.from_dict(data, "scenario")
    except ScenarioError as e:
        assert "\n" not in str(e)
        return
    assert scenario.n_robots >= 1 and scenario.sources


@QUICK
@given(text=st.text(max_size=200) | JSON.map(lambda v: json.dumps(v, allow_nan=True)))
def test_any_text_is_json_or_a_one_line_error(text: str) -> None:
    try:
        load_json(text, "f")
    except ScenarioError as e:
        assert "\n" not in str(e)


PACKABLE = st.recursive(  # what msgpack can carry: integers within 64 bits
    st.none()
    | st.booleans()
    | st.integers(min_value=-(2**63), max_value=2**64 - 1)
    | st.floats(allow_nan=True, allow_infinity=True)
    | st.text(max_size=8)
    | st.binary(max_size=16),
    lambda children: (
        st.lists(children, max_size=4) | st.dictionaries(st.text(max_size=8), children, max_size=4)
    ),
    max_leaves=20,
)
MESSAGES = st.fixed_dictionaries(
    {
        "v": st.sampled_from([1, 1, 2, True]),
        "kind": st.sampled_from(sorted(SCHEMAS)) | st.text(max_size=6),
        "from": st.integers(min_value=-3, max_value=2**64 - 1),
        "t": st.integers(min_value=-3, max_value=2**64 - 1),
        "r": st.integers(min_value=-3, max_value=2**11),
        "to": st.none() | st.integers(min_value=-3, max_value=5),
        "body": st.dictionaries(st.text(max_size=10), PACKABLE, max_size=4),
    }
)
BOUNDS: Bounds = ((0.0, 10.0), (0.0, 10.0))


@QUICK
@given(data=st.binary(max_size=300) | MESSAGES.map(lambda m: msgpack.packb(m)))
def test_any_bytes_decode_to_a_message_or_invalid(data: bytes) -> None:
    try:
        msg = decode(data, bounds=BOUNDS, n_robots=3)
    except InvalidMessage:
        return
    assert msg.kind in SCHEMAS and msg.t >= 0
