"""The exceptions of cpartnr.

Every error a user can cause is a :class:`CpartnrError`; the command line turns it into
one sentence on stderr and exit code 2, never a traceback::

    CpartnrError            a user mistake: bad file, bad flag mix, bad config
    ├── InputFileError      a file that does not parse or validate (names file, field, reason)
    ├── ConfigMismatchError --resume with a configuration that differs from run.json
    ├── UnknownNameError    an agent kind, planner, provider or episode id that does not exist
    └── WriteError          a file that cannot be written (full disk, read-only folder) or
                            would land outside its run directory
    InfrastructureError     not the user's fault: LLM server gone, planner crashed
    └── LLMError            the LLM server could not give an answer within the retry limit
"""

from __future__ import annotations

from pathlib import Path


class CpartnrError(Exception):
    """A mistake in what the user handed in; shown as one sentence, exit code 2."""


class InputFileError(CpartnrError):
    """A file that does not parse or does not validate.

    Args:
        path: the file.
        field: the dotted field path inside the file (or a line number), "" if none.
        reason: what is wrong, one sentence without a final period.
    """

    def __init__(self, path: Path | str, field: str, reason: str) -> None:
        self.path = str(path)
        self.field = field
        self.reason = reason
        where = f"{self.path}: {field}: " if field else f"{self.path}: "
        super().__init__(f"{where}{reason}")


class FieldError(ValueError):
    """Raised inside a model validator: a check that knows the field it concerns (``doors.3``).

    :func:`cpartnr.io.validate` joins the field to the model's place in the file.
    """

    def __init__(self, field: str, message: str) -> None:
        super().__init__(message)
        self.field = field


class ConfigMismatchError(CpartnrError):
    """A resume whose configuration differs from the one the run directory was made with."""


class UnknownNameError(CpartnrError):
    """A name (agent kind, planner, episode id, ...) that is not registered or not present."""


class WriteError(CpartnrError):
    """A file the command cannot write, or must not (a path leaving its run directory).

    The message is one sentence naming the file and why; nothing half written is left.
    """


class InfrastructureError(Exception):
    """A failure of the machinery, not of the task: the episode ends with status 'error'."""


class LLMError(InfrastructureError):
    """The LLM server gave no usable answer within the retry limit."""
