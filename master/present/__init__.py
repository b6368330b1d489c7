"""What people read: figures (:mod:`.plots`, :mod:`.track_plots`), the design-review report (:mod:`.report`)
and KPI values in display units (:mod:`.display`)."""
