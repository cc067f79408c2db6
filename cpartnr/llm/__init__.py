"""LLM access: an OpenAI-compatible client, its response cache, and the embedded server."""
