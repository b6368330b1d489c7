"""qsslap app: a local web app comparing a working copy of a car with its baseline (``qsslap app``)."""
