# Feature-table caches (keyed by data, split, feature config and feature code)
dir: data/cache
shards: 1
shard: null             # I/N: build only shard I of N (parallel workers); shards merge on load
