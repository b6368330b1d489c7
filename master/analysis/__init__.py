"""Analyses of results: the paper's comparison tables (:mod:`.compare`), FSAE/FSG points (:mod:`.points`),
the fit of the model to a logged lap (:mod:`.correlate`), the warnings users see where a number stops meaning
what it seems (:mod:`.warnings`), unique car labels (:mod:`.labels`)."""
