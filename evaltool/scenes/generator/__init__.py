"""Procedural multi-room apartments with labelled furniture (deterministic by seed)."""

from evaltool.scenes.generator.apartment import (
    GENERATOR_VERSION,
    GeneratedApartment,
    GeneratorConfig,
    generate_apartment,
    generate_scene,
)

__all__ = ["GENERATOR_VERSION", "GeneratedApartment", "GeneratorConfig", "generate_apartment", "generate_scene"]
