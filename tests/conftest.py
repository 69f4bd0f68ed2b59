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


@pytest.fixture(scope="session", autouse=True)
def _compiled_code_cache(tmp_path_factory):
    """Compiled-code cache of the test session: a temporary folder, never the user's cache.

    The other tests exercise the physics on CasADi's virtual machine unless SPIN_OCP_COMPILE is set
    (compiling every NLP they build would add minutes); tests/test_compiled.py compiles explicitly
    and checks that compiled and virtual-machine results agree.
    """
    os.environ.setdefault("SPIN_OCP_CACHE", str(tmp_path_factory.mktemp("spin_ocp_cache")))
    os.environ.setdefault("SPIN_OCP_COMPILE", "0")
    yield
