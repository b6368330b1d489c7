"""The vehicle FMU: its build, and the backend the master walks through it.

* :mod:`.build`: the FMU built from the installed package (FMI 2.0 with the native layer, or FMI 3.0);
* :mod:`.description`: an FMU file checked before anything is extracted, and its modelDescription;
* :mod:`.cache`: the extraction cache of unpacked FMUs (bounded, shared by processes);
* :mod:`.host`: one FMU instance through fmpy (loaded, initialised, its C calls bound, freed), with its
  FMI 2.0 and 3.0 paths in :mod:`.fmi2` and :mod:`.fmi3`;
* :mod:`.backend`: :class:`~.backend.FMUVehicle`, the capability backend on such an instance;
* :mod:`.errors`: the input error these modules raise.
"""
