"""The parameter table all three nodes share (mpc3_common.param_table): checks, descriptors, run-time changes."""

from __future__ import annotations

import math

import pytest
from rcl_interfaces.msg import ParameterType

from mpc3_common.param_table import ParamSpec, by_name, refuse_change
from mpc3_differential.params import SPEC as DIFFERENTIAL
from mpc3_differential.params import check
from mpc3_monitor.monitor_params import SPECS as MONITOR_SPECS
from mpc3_sim.sim_params import SPEC_BY_NAME as SIM

TABLE = by_name([
    ParamSpec("rate", 30.0, "A rate.", 0.1, 1000.0, dynamic=True, unit="Hz"),
    ParamSpec("mode", "lockstep", "A mode.", choices=("lockstep", "realtime")),
    ParamSpec("divider", 1, "A divider.", 1, 100, dynamic=True),
])


def test_a_static_parameter_keeps_its_value_a_dynamic_one_is_checked():
    assert refuse_change(TABLE, "mode", "realtime", "lockstep") == "mode cannot change while the node runs (restart it)"
    assert refuse_change(TABLE, "mode", "lockstep", "lockstep") is None      # the same value again is fine
    assert refuse_change(TABLE, "rate", 60.0, 30.0) is None
    assert refuse_change(TABLE, "rate", 0.0, 30.0) == "rate: 0.0 is not in [0.1, 1000] Hz"
    assert refuse_change(TABLE, "rate", math.nan, 30.0) == "rate: nan is not finite"
    assert refuse_change(TABLE, "divider", True, 1) == "divider: True is not a number in [1, 100]"
    assert refuse_change(TABLE, "divider", 2.5, 1) == "divider: 2.5 is not an integer in [1, 100]"
    assert refuse_change(TABLE, "use_sim_time", True, False) is None          # not in the table: not ours


def test_descriptors_carry_the_type_and_the_range():
    d = TABLE["divider"].descriptor()
    assert d.type == ParameterType.PARAMETER_INTEGER and d.integer_range[0].to_value == 100
    d = TABLE["rate"].descriptor()
    assert d.type == ParameterType.PARAMETER_DOUBLE and d.floating_point_range[0].from_value == pytest.approx(0.1)
    assert not d.read_only and d.additional_constraints == "allowed: [0.1, 1000] Hz"
    assert TABLE["mode"].descriptor().additional_constraints == "cannot change while the node runs"
    # a double takes an integer (`-p rate:=60`); check() still refuses what is not a number
    assert TABLE["rate"].descriptor().dynamic_typing
    assert not TABLE["divider"].descriptor().dynamic_typing and not TABLE["mode"].descriptor().dynamic_typing
    assert TABLE["rate"].check(60) is None
    assert TABLE["rate"].check("fast") == "'fast' is not a number in [0.1, 1000] Hz"


def test_the_differential_words_its_refusals_like_the_other_nodes():
    assert check("max_speed", 0.0) == "0.0 is not in [0.01, 1000] rad/s"
    assert check("drivetrain", "tank") == "'tank' is not one of ood3, rigid, mrinspect, predefined"
    assert check("state_publish_divider", 2) is None and check("use_sim_time", True) is None
    assert refuse_change(DIFFERENTIAL, "k", 40.0, 20.0) == "k cannot change while the node runs (restart it)"


@pytest.mark.parametrize("table", [DIFFERENTIAL, SIM, by_name(MONITOR_SPECS)], ids=["differential", "sim", "monitor"])
def test_every_default_passes_its_own_check(table):
    assert {name: spec.check(spec.default) for name, spec in table.items() if spec.check(spec.default)} == {}
