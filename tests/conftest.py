"""Shared test setup: headless matplotlib, the test helpers' directory, and the shared certificates.

Helpers live in modules next to the tests and are imported by name (pytest puts this directory on
``sys.path``): :mod:`helpers_certificates` (a small verifier-certified square plan) and
:mod:`fake_certificates` (a duck-typed certificate for plumbing tests, never a verified plan),
:mod:`helpers_geometry` (shapely reference geometry to check the vectorised one against).
"""

from __future__ import annotations

import os

import pytest

os.environ.setdefault("MPLBACKEND", "Agg")  # figures are written to files, never shown


@pytest.fixture(scope="session")
def cert():
    """The verifier-certified closing plan on the square (:func:`helpers_certificates.square_certificate`);
    a test module may define its own ``cert`` fixture instead."""
    from helpers_certificates import square_certificate

    return square_certificate()
