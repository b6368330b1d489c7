"""Readers and writers at the edges: track files (qsslap CSV, OptimumLap .OLTra) and results."""
