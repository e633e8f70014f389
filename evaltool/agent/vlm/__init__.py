"""A VLM behind the OpenAI-compatible chat-completions protocol: client, record/replay cache, prompts,
reply validation, token/cost accounting, and the ``vlm`` decision maker.

Only the standard library speaks HTTP here, so a hosted API and a local server (vLLM, Ollama,
llama.cpp server) are reached the same way, by base URL. The API key is read from the environment
variable the config names at request time and is never written anywhere (logs, cache, manifest,
error messages).
"""
