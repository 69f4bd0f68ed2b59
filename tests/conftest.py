"""Shared fixtures: the shipped default aircraft (SYNTHETIC tables) and its model, built once."""

import os

import pytest

os.environ.setdefault("MPLBACKEND", "Agg")


@pytest.fixture(scope="session")
def aircraft():
    """The shipped Wamira-like aircraft (synthetic data)."""
    from spin_ocp import load_aircraft

    return load_aircraft("wamira_like")


@pytest.fixture(scope="session")
def model(aircraft):
    """SpinModel of the default aircraft."""
    from spin_ocp.dynamics import SpinModel

    return SpinModel(aircraft)
