"""Place recognition: the modes, K-NN over features (eq. 8), Scan Context, localizing a set of queries."""
