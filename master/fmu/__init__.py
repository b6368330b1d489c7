"""The vehicle FMU: its build (:mod:`.build`) and the backend that walks it (:mod:`.backend`)."""
