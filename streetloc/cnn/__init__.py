"""The Table I CNN: the network, its micro-batched training step, training images, one model per source."""
