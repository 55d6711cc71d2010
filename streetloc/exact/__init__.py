"""Arithmetic whose result bits do not depend on the x86-64 CPU (numpy and torch kernels pinned)."""
