"""The MJCF models, installed as the package data of ``hydrosim.models`` (see hydrosim.bundled)."""
