"""The bundled case study (paper §4): the case files ``tubular-*.yaml`` (README.md).

They are generated from a parametrized reconstruction of the tubular structure by calibration
code outside the library (``bench/casestudy``: the generator ``tubular.py`` and the score
against the published facts ``score.py``), which the library never imports.
"""
