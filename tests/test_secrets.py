"""The process's secrets are masked in every form they take in a text."""

from __future__ import annotations

import json
import urllib.parse

from evaltool.secrets import redact, redact_obj, register_secret


def test_a_registered_secret_is_masked_raw_json_escaped_and_url_encoded():
    key = "sk-test/ab+cd=\"ef"
    register_secret(key)
    texts = [f"Bearer {key}", json.dumps({"auth": key}), json.dumps(key).replace("/", "\\/"),
             f"https://x/?k={urllib.parse.quote(key, safe='')}", f"k={urllib.parse.quote_plus(key)}"]
    for t in texts:
        assert "sk-test" not in redact(t) and "***" in redact(t), t
    assert redact("nothing secret here") == "nothing secret here"
    assert redact_obj({"a": [f"x{key}y", 3, None], key: True}) == {"a": ["x***y", 3, None], "***": True}
    register_secret(None)
    register_secret("")
    assert redact("") == ""
