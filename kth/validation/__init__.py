"""Checks of the model against published references, above kth.body and kth.results (they build models and write
tables): ``muscle_geometry``, the muscle lengths and moment arms against OpenSim (``kth validate``)."""
