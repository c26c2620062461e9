"""Shared fixtures: paths into the repository and the ADMIRE model."""
from pathlib import Path

import pytest

from admire_sim_ros.linear_model import load_linear_model

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / 'config'


@pytest.fixture(scope='session')
def root():
    return ROOT


@pytest.fixture(scope='session')
def config_dir():
    return CONFIG


@pytest.fixture(scope='session')
def admire():
    return load_linear_model(CONFIG / 'admire' / 'admire_linear.json')
