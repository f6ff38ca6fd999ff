"""The bundled scenarios and sweeps, installed as the package data of ``hydrosim.scenarios`` (see hydrosim.bundled)."""
