"""Models of the plant.  ``model_for_library`` rebuilds a library's model from
the bounds and input limits stored in the file (the online side needs nothing
else)."""

from __future__ import annotations

from funnelkit.models.base import Model, UncertaintyBounds
from funnelkit.models.plane2d import Plane2D

MODELS = {"plane2d": Plane2D}


def model_for_library(library) -> Model:
    bounds = UncertaintyBounds(
        v_nominal=library.v_nominal,
        v_min=library.v_min,
        v_max=library.v_max,
        wind_min=library.wind_min,
        wind_max=library.wind_max,
        wind_set=library.wind_set,
    )
    return MODELS[library.model](
        bounds, input_min=library.input_min, input_max=library.input_max
    )


__all__ = ["Model", "UncertaintyBounds", "Plane2D", "model_for_library", "MODELS"]
