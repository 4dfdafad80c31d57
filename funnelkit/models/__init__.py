"""Models of the plant.  ``MODELS`` registers each by name; ``model_for_library``
rebuilds a library's model from the parameters and input limits stored in the
file (the online side needs nothing else).  A new robot is one module here, a
row in ``MODELS``, a config, and a row in ``tests/model_cases.py``."""

from __future__ import annotations

from funnelkit.models.base import Model
from funnelkit.models.plane2d import Plane2D, UncertaintyBounds
from funnelkit.models.quad2d import Quad2D
from funnelkit.models.quad3d import Quad3D
from funnelkit.models.uncertainty import UncertaintySet

MODELS = {"plane2d": Plane2D, "quad2d": Quad2D, "quad3d": Quad3D}


def model_for_library(library) -> Model:
    return MODELS[library.model].from_parameters(
        library.parameters, library.input_min, library.input_max
    )


__all__ = ["Model", "UncertaintyBounds", "UncertaintySet", "Plane2D", "Quad2D", "Quad3D",
           "model_for_library", "MODELS"]
