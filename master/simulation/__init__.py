"""Running the model: :func:`.simulate.simulate` (one lap or run on a backend), its :class:`.results.Result`
(channels and KPIs), and the FSAE events (:mod:`.events`)."""
