"""The embedded benchmarks: manifests, routes, instructions, episode generation, the cached builder."""
