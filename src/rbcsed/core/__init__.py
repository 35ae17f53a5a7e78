"""The small core every other package uses.

- :mod:`rbcsed.core.units`: the LAMMPS ``units micro`` system and the conversions from SI;
- :mod:`rbcsed.core.constants`: the shared values (body temperature, the seed paper's numbers, the RBC radius, ...);
- :mod:`rbcsed.core.geometry`: the periodic box (minimum image, wrapping) and the inside-a-closed-surface test;
- :mod:`rbcsed.core.artifact`: the base of the typed JSON artifacts (schema version, JSON Schema, to/from JSON);
- :mod:`rbcsed.core.errors`, :mod:`rbcsed.core.inputs`, :mod:`rbcsed.core.stats`: user-facing errors, file readers,
  statistical errors of time series.
"""
