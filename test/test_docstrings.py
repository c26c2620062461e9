"""The examples in the core modules' docstrings run and give what they show (doctest), so that a
newcomer can trust them."""
import doctest
import importlib

import pytest

MODULES = ('admire_sim_ros.checks', 'admire_sim_ros.scenario',
           'admire_sim_ros.aircraft.linear_model', 'pftc_ros.sim.tables',
           'pftc_ros.synthesis.faults', 'pftc_ros.sim.metrics', 'pftc_ros.sim.simulate',
           'pftc_ros.synthesis.sixdof_loop', 'admire_sim_ros.aircraft.sixdof',
           'admire_sim_ros.aircraft.turbulence', 'admire_sim_ros.voting')


@pytest.mark.parametrize('name', MODULES)
def test_docstring_examples(name):
    result = doctest.testmod(importlib.import_module(name), optionflags=doctest.ELLIPSIS)
    assert result.attempted > 0, f'{name}: no examples found'
    assert result.failed == 0, f'{name}: {result.failed} of {result.attempted} examples failed'
