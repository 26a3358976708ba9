# Full size, the paper's rules made consistent (spec §2.4); the default for GPU training on real data.
base: paper
