"""The model's data and definitions: tracks and their meshes (:mod:`.track`), the stated limits of
inputs and meshes (:mod:`.limits`), the vehicle's own KPIs (:mod:`.vehicle_kpis`)."""
