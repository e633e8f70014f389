"""The embedded benchmarks: manifests, routes, instructions, episode generation, sizes, the cached builder."""
