"""The bundled case study (paper §4): the case files and the parametrized reconstruction of the
tubular structure they are generated from (:mod:`rcdpr.cases.tubular`) and its score against
the published facts (:mod:`rcdpr.cases.score`).
"""
