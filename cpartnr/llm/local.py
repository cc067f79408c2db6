"""The embedded model's names and sizes, shared by the options and the server process."""

from __future__ import annotations

LOCAL_MODEL = "smollm2-135m-instruct"
"""The name the embedded server gives SmolLM2-135M-Instruct (its ``--model_alias``)."""
LOCAL_N_CTX = 4096
"""The embedded server's context in tokens (SmolLM2 was trained on 8192; half keeps each
saved prompt state small, and the history is shortened to fit)."""
