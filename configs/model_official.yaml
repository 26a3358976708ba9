# Bit-compatible with the authors' release (their checkpoints run unchanged).
base: official
