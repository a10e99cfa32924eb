"""Ingest: validate one raw session and decode it onto the camera-frame timeline."""
