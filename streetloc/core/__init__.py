"""Shared plumbing: atomic file formats, logging, the stage entry, the executor, the evaluation protocols."""
