"""Versioned prompt templates (YAML files in ``prompts/``): ``name``, ``version``, ``system``,
``user`` and ``repair``.

``system`` is sent verbatim, exactly as written (braces included). ``user`` and ``repair`` are
``str.format`` templates whose ``{fields}`` the caller fills in; they may hold no literal braces, so
no text ever reaches the model with doubled braces. A prompt's tag (``name@vN``) is part of every
request's cache key and of each cache entry, and its text is part of the request, so editing a
template (and bumping its version) misses the record/replay cache instead of replaying replies to a
different question.
"""

from __future__ import annotations

import string
from dataclasses import dataclass
from functools import cache
from pathlib import Path

from evaltool.errors import ConfigError
from evaltool.io.yamlfiles import load_yaml

PROMPT_DIR = Path(__file__).resolve().parent / "prompts"


def template_fields(template: str) -> tuple[str, ...]:
    """The ``{field}`` names of a template, in order; literal braces (``{{``, ``}}``) are refused."""
    names = []
    for literal, name, spec, conv in string.Formatter().parse(template):
        if "{" in literal or "}" in literal:
            raise ValueError("a template holds literal braces; write the text without them")
        if name is not None:
            if not name.isidentifier() or spec or conv:
                raise ValueError(f"field {{{name}}} is not a plain {{name}}")
            names.append(name)
    return tuple(names)


@dataclass(frozen=True)
class Prompt:
    name: str
    version: int
    system: str
    user: str
    repair: str = ""

    @property
    def tag(self) -> str:
        return f"{self.name}@v{self.version}"

    def _render(self, which: str, values: dict) -> str:
        template = getattr(self, which)
        missing = [f for f in template_fields(template) if f not in values]
        if missing:
            raise ConfigError(f"prompt {self.tag}: {which} needs the field(s) {', '.join(missing)}")
        return template.format(**values)

    def render_user(self, **values) -> str:
        """The user text with its fields filled in."""
        return self._render("user", values)

    def render_repair(self, **values) -> str:
        """The repair request's text (``problem`` and the prompt's own fields filled in)."""
        return self._render("repair", values)


@cache
def load_prompt(name: str) -> Prompt:
    """The template ``prompts/<name>.yaml``, checked: an integer version, a ``user`` template, and
    templates without literal braces (the ``system`` text, sent verbatim, may hold any)."""
    path = PROMPT_DIR / f"{name}.yaml"
    if not path.is_file():
        known = ", ".join(sorted(p.stem for p in PROMPT_DIR.glob("*.yaml")))
        raise ConfigError(f"unknown prompt {name!r}; known: {known}", path=path)
    doc = load_yaml(path, "prompt template")
    if not isinstance(doc, dict) or not isinstance(doc.get("version"), int) or not isinstance(doc.get("user"), str):
        raise ConfigError("a prompt template needs an integer 'version' and a 'user' text", path=path)
    prompt = Prompt(str(doc.get("name", name)), int(doc["version"]), str(doc.get("system") or ""), doc["user"],
                    str(doc.get("repair") or ""))
    for which in ("user", "repair"):
        try:
            template_fields(getattr(prompt, which))
        except ValueError as exc:
            raise ConfigError(f"{which}: {exc}", path=path) from None
    return prompt
