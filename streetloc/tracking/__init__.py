"""Localization over a drive: the Bayes filter, registration following, the tracked tables."""
