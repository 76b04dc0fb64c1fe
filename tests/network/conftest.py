"""Shared fixtures of the network tests (the cache goes to a temporary folder)."""

from __future__ import annotations

import pytest

from uavhitch.network import build_multimodal_network, load_city


@pytest.fixture(autouse=True)
def _private_cache(
    tmp_path_factory: pytest.TempPathFactory, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("UAVHITCH_CACHE", str(tmp_path_factory.getbasetemp() / "uavhitch-cache"))


@pytest.fixture(scope="session")
def coquimbo():
    return load_city("coquimbo", use_cache=False)


@pytest.fixture(scope="session")
def default_network(coquimbo):
    return build_multimodal_network(coquimbo, n_interchanges=60, n_routes=60, seed=0)
