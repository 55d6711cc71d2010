"""Metrics (eq. 9–12, Recall@1; pure functions), the per-query tables read back, the figures."""
