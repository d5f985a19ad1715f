"""Integrators by name. Each is a callable (scene, settings, reporter) -> Result."""
from __future__ import annotations

from ..settings import SettingsError


def get_integrator(method: str):
    """Return the integrator for `method`; unknown names are rejected with the known ones."""
    from . import registry
    try:
        return registry.INTEGRATORS[method]
    except KeyError:
        known = ", ".join(sorted(registry.INTEGRATORS))
        raise SettingsError(f"method '{method}' is not available (available: {known})") from None
