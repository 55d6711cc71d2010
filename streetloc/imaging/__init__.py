"""The images the CNN reads: PCA 2.5D (eq. 1–3), IHS fusion (eq. 4–7), depth to 2.5D, DROR, the
image kinds, the images stage's files read back. No torch."""
