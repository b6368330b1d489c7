"""Files in and out: track and vehicle files (qsslap CSV and TOML, OptimumLap .OLTra and .OLVeh), tracks from
data (:mod:`.importers`), the one writer (:mod:`.outputs`), the one unpacker (:mod:`.archive`), the cache root
(:mod:`.cache`) and where the bundled data is (:mod:`.bundled`)."""
