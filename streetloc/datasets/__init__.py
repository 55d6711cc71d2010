"""Drives recorded elsewhere, read and localized against the pipeline's map."""
