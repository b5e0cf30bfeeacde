"""Calibration and documentation code of the case study (paper §4), outside the library.

The library (``src/rcdpr``) bundles the case files and never imports this package; the scripts
of ``bench/`` (``calibrate_reconstruction.py``, ``reproduce_section4.py``, ...) and the tests
use it:

* :mod:`casestudy.paper` -- the paper's published numbers (Tables 1-4, the §4 counts);
* :mod:`casestudy.tubular` -- the parametrized reconstruction of the tubular structure and
  the generator of the bundled case files (``src/rcdpr/cases/tubular-*.yaml``);
* :mod:`casestudy.score` -- the score of a reconstruction against the published facts;
* :mod:`casestudy.analysis` -- the §4 analysis of a map (thresholds, planners, Table 2-3);
* :mod:`casestudy.page` -- the page ``docs/results.md`` of that analysis.

Import it with ``bench/`` on ``sys.path``: a script of ``bench/`` has it, the tests have it from
``pythonpath`` in ``pyproject.toml``'s pytest options.
"""
