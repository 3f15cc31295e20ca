"""RunConfig: frozen, checked when built (one BenchError naming the field and the fix), and serialisable."""
import json
import time
from dataclasses import FrozenInstanceError, replace
from pathlib import Path

import pytest

from bench.errors import BenchError
from bench.sweep import QUICK, RunConfig
from bench.timing import TimingPlan


def test_a_config_is_frozen_and_changed_by_replace():
    config = RunConfig()
    with pytest.raises(FrozenInstanceError):
        config.out = Path("elsewhere")
    moved = replace(config, out="elsewhere")
    assert moved.out == Path("elsewhere") and config.out == Path("out")


def test_sequences_are_kept_as_tuples():
    config = RunConfig(sizes=[[64, 48]], levels=[0.25, 1], samplings=["1"], targets=[0.9], scene="s.toml",
                       row_tags={"worker": "w1", "host": "h"})
    assert config.sizes == ((64, 48),) and config.levels == (0.25, 1) and config.samplings == ("1",)
    assert config.targets == (0.9,) and config.scene == Path("s.toml")
    assert config.row_tags == (("worker", "w1"), ("host", "h"))
    hash(config)  # every field is a value


@pytest.mark.parametrize("change, message", [
    (dict(total_budget=-3.0), r"^RunConfig.total_budget -3.0: give a positive number of seconds \(--total-budget\)$"),
    (dict(total_budget=float("nan")), r"^RunConfig.total_budget nan: "),
    (dict(levels=()), r"^RunConfig.levels is empty: give at least one level"),
    (dict(levels=(0.5, -1)), r"^RunConfig.levels -1: give levels from 1e-06 to 4096"),
    (dict(levels="0.5"), r"^RunConfig.levels '0.5': give a list"),
    (dict(sizes=[]), r"^RunConfig.sizes is empty"),
    (dict(sizes=[(640, 0)]), r"^RunConfig.sizes \(640, 0\): give positive integer \(width, height\) pairs"),
    (dict(sizes=[(640,)]), r"^RunConfig.sizes \(640,\): give \(width, height\) pairs"),
    (dict(sizes=[(64.5, 48)]), r"^RunConfig.sizes \(64.5, 48\)"),
    (dict(samplings=()), r"^RunConfig.samplings is empty"),
    (dict(targets=(0.9, 1.5)), r"^RunConfig.targets 1.5: give highlight-SSIM targets in \(0, 1\]"),
    (dict(targets=(True,)), r"^RunConfig.targets True"),
    (dict(method="quadrics"), r"^RunConfig.method 'quadrics': choose one of meshoptimizer"),
    (dict(framing="most"), r"^RunConfig.framing 'most': choose body or all \(--framing\)$"),
    (dict(reference_factor=0), r"^RunConfig.reference_factor 0: "),
    (dict(check_factor=-1), r"^RunConfig.check_factor -1: "),
    (dict(plan={"budget": 1.0}), r"^RunConfig.plan \{'budget': 1.0\}: give a bench.timing.TimingPlan$"),
    (dict(resume="yes"), r"^RunConfig.resume 'yes': give true or false$"),
    (dict(model=""), r"^RunConfig.model '': give a model source"),
    (dict(clock=3), r"^RunConfig.clock 3: give a callable"),
    (dict(row_tags=[("worker",)]), r"^RunConfig.row_tags"),
])
def test_a_bad_value_is_one_error_naming_the_field_and_the_fix(change, message):
    with pytest.raises(BenchError, match=message) as caught:
        RunConfig(**change)
    assert "\n" not in str(caught.value)


def test_replace_is_checked_too():
    with pytest.raises(BenchError, match="RunConfig.total_budget"):
        replace(RunConfig.quick(), total_budget=0)


def test_to_dict_is_json_and_from_dict_gives_the_same_config():
    config = RunConfig.quick(model="builtin:torus:8", scene=Path("/tmp/scene.toml"), out=Path("/tmp/out"),
                             framing="all", ablate=True, row_tags={"worker": "w", "gl_renderer": "llvmpipe"},
                             plan=replace(QUICK.plan, batch=4))
    data = config.to_dict()
    assert json.loads(json.dumps(data)) == data
    assert data["plan"]["batch"] == 4 and data["sizes"] == [[640, 360]] and data["clock"] == "time.perf_counter"
    back = RunConfig.from_dict(json.loads(json.dumps(data)))
    assert back == config and back.clock is time.perf_counter and isinstance(back.plan, TimingPlan)
    assert RunConfig.from_dict(RunConfig().to_dict()) == RunConfig()


def test_from_dict_refuses_unknown_fields_and_bad_values_in_one_line():
    data = RunConfig().to_dict()
    with pytest.raises(BenchError, match=r"^RunConfig has no field frame: remove it$"):
        RunConfig.from_dict({**data, "frame": "body"})
    with pytest.raises(BenchError, match=r"^RunConfig.plan .*budget"):
        RunConfig.from_dict({**data, "plan": {**data["plan"], "budget": -1}})
    with pytest.raises(BenchError, match=r"^RunConfig.clock 'time.time': give time.perf_counter$"):
        RunConfig.from_dict({**data, "clock": "time.time"})


def test_a_test_clock_does_not_travel_as_text():
    config = RunConfig(clock=lambda: 0.0)
    with pytest.raises(BenchError, match="cannot be written"):
        config.to_dict()
