"""What a VLM set-up needs, checked when the config loads, before any request is sent or billed:
the API key (set, and sendable as an HTTP header value, never shown), the cache folder (usable for
the cache mode) and no secret inside a config value.

:class:`VLMSetupError` is a failure no request can get past (the key, authentication, a server never
reached, a ``replay-only`` miss, a cache folder that stops working): it stops the run with one line
and exit status 2 instead of letting the fallback maker decide every step of a run that looks complete.
"""

from __future__ import annotations

import errno
import os
import tempfile
from pathlib import Path

from evaltool.errors import ConfigError, VLMError
from evaltool.secrets import register_secret


class VLMSetupError(VLMError):
    """A VLM set-up that cannot work for any request; it stops the run (``stops_run``)."""

    stops_run = True


_NAMES = {"\r": "a carriage return (\\r)", "\n": "a line feed (\\n)", " ": "a space", "\t": "a tab"}


def _char(c: str) -> str:
    if c in _NAMES:
        return _NAMES[c]
    return f"a control character (U+{ord(c):04X})" if ord(c) < 0x20 or ord(c) == 0x7F else "a non-ASCII character"


def key_problem(name: str, value: str | None) -> str | None:
    """Why the value of the variable ``name`` cannot be sent as ``Authorization: Bearer <key>``
    (``None`` when it can). The text never holds the value or any part of it."""
    if not value:
        return (f"environment variable {name} (api_key_env) is not set: export it with the API key, "
                "or set api_key_env: '' for a server without a key")
    bad = [i for i, c in enumerate(value) if not 0x21 <= ord(c) <= 0x7E]
    if not bad:
        return None
    i, n = bad[0], len(value)
    where = "at its end" if i == n - 1 else "at its start" if i == 0 else f"at character {i + 1} of {n}"
    hint = ("strip it, e.g. export NAME=\"$(tr -d '\\r\\n' < key.txt)\"" if value[i] in "\r\n"
            else "give the key alone, without 'Bearer '" if value.lower().startswith("bearer ")
            else "an API key is printable ASCII without spaces")
    return (f"environment variable {name} (api_key_env) holds {_char(value[i])} {where} (the value is not shown) "
            f"and cannot be sent as an HTTP header: {hint.replace('NAME', name)}")


def _registered(value: str | None) -> str | None:
    """``value``, registered as a secret, and so is its stripped form (a server may trim what it echoes)."""
    register_secret(value)
    if value:
        register_secret(value.strip())
    return value


def read_key(name: str) -> str | None:
    """The API key in the variable ``name`` (``""``: no key), registered for redaction and checked."""
    if not name:
        return None
    value = _registered(os.environ.get(name))
    problem = key_problem(name, value)
    if problem:
        raise VLMSetupError(problem)
    return value


def cache_dir_problem(root: str, mode: str) -> str | None:
    """Why ``root`` cannot serve as the cache folder of ``mode`` (``None`` when it can): a file, a path
    below a file, a symlink loop, an over-long name, a folder that cannot be written (``record``,
    ``replay``), or one that does not exist (``replay-only``: nothing to replay)."""
    if mode == "off":
        return None
    p = Path(os.path.expanduser(str(root)))
    try:
        st = os.stat(p)
    except FileNotFoundError:
        st = None
    except OSError as exc:
        what = {errno.ENOTDIR: "a path below a file", errno.ELOOP: "a symlink loop",
                errno.ENAMETOOLONG: "a path or name too long for the file system"}.get(exc.errno, exc.strerror)
        return f"cannot use it as the cache folder: {what}"
    if st is not None:
        if not os.path.isdir(p):
            return "is a file, not a folder"
        if mode == "replay-only":
            return None if os.access(p, os.R_OK | os.X_OK) else "cannot be read"
        return _probe(p)
    if mode == "replay-only":
        return "does not exist: replay-only has no cached reply to replay (record first, or use cache_mode: replay)"
    anc = p
    while True:
        try:
            os.lstat(anc)
        except FileNotFoundError:
            anc = anc.parent
            continue
        except OSError as exc:
            return f"cannot use it as the cache folder: {exc.strerror}"
        break
    if not anc.exists():  # it is there (lstat) but does not resolve
        return f"{anc} is a link that leads nowhere (dangling or a loop)"
    if not anc.is_dir():
        return f"is below {anc}, a file"
    return _probe(anc)


def _probe(folder: Path) -> str | None:
    try:
        fd, tmp = tempfile.mkstemp(prefix=".evaltool-write-check-", dir=folder)
        os.close(fd)
        os.unlink(tmp)
    except OSError as exc:
        return f"cannot write in {folder} ({exc.strerror}); the replies would be paid for and lost"
    return None


def preflight(cfg, *, sends: bool) -> None:
    """Check ``cfg`` (a :class:`~evaltool.agent.vlm.config.VLMClientConfig`) against this machine: the
    key when requests may be sent (``sends``; a ``replay-only`` cache sends none), the cache folder
    for its mode, and that the key's value is in no config value (the config reaches the manifest).
    Raises :class:`ConfigError` with one line naming the field."""
    value = _registered(os.environ.get(cfg.api_key_env) if cfg.api_key_env else None)
    if value and len(value.strip()) >= 4:
        for field in ("base_url", "model", "cache_dir"):
            if value.strip() in str(getattr(cfg, field)):
                raise ConfigError(f"{field} holds the value of {cfg.api_key_env} (the API key; not shown): "
                                  "the key goes only in that variable, never in a config")
    if not sends:
        return
    if cfg.cache_mode != "replay-only" and cfg.api_key_env:
        problem = key_problem(cfg.api_key_env, value)
        if problem:
            raise ConfigError(f"api_key_env = {cfg.api_key_env!r}: {problem}")
    problem = cache_dir_problem(cfg.cache_dir, cfg.cache_mode)
    if problem:
        raise ConfigError(f"cache_dir = {cfg.cache_dir!r}: {problem}")


def fallback_warning(vlm_usage: dict | None) -> str | None:
    """The warning of a run whose every decision came from the VLM maker's fallback (``None``
    otherwise, and for a dry run, whose decisions are the fallback's by design): such a run holds the
    fallback's results, not the model's."""
    u = vlm_usage or {}
    n, fb = u.get("vlm_decisions", 0), u.get("vlm_fallbacks", 0)
    if not n or fb < n:
        return None
    return (f"every one of the {n} VLM decisions came from the fallback maker (0 usable replies: "
            f"{u.get('vlm_failures', 0)} failed requests or replies, {u.get('vlm_repairs', 0)} repairs); this run "
            "holds the fallback's results, not the model's: see the rationale of the decisions and the rows' vlm_* counts")
