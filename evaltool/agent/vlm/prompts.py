"""Versioned prompt templates (YAML files in ``prompts/``): ``name``, ``version``, ``system``, ``user``.

Templates use ``str.format`` fields; literal braces are doubled. A prompt's version goes into the
decision record and the run manifest; its text is part of every request, so editing a template
misses the record/replay cache instead of replaying replies to a different question.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache
from pathlib import Path

from evaltool.errors import ConfigError
from evaltool.io.yamlfiles import load_yaml

PROMPT_DIR = Path(__file__).resolve().parent / "prompts"


@dataclass(frozen=True)
class Prompt:
    name: str
    version: int
    system: str
    user: str

    @property
    def tag(self) -> str:
        return f"{self.name}@v{self.version}"


@cache
def load_prompt(name: str) -> Prompt:
    """The template ``prompts/<name>.yaml``."""
    path = PROMPT_DIR / f"{name}.yaml"
    if not path.is_file():
        known = ", ".join(sorted(p.stem for p in PROMPT_DIR.glob("*.yaml")))
        raise ConfigError(f"unknown prompt {name!r}; known: {known}", path=path)
    doc = load_yaml(path, "prompt template")
    if not isinstance(doc, dict) or not isinstance(doc.get("version"), int) or not isinstance(doc.get("user"), str):
        raise ConfigError("a prompt template needs an integer 'version' and a 'user' text", path=path)
    return Prompt(str(doc.get("name", name)), int(doc["version"]), str(doc.get("system") or ""), doc["user"])
