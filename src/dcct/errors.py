"""User-facing errors.

A `DcctError` carries one line that names the problem and the fix. The CLI prints it as
``error: <message>`` and exits with status 2, without a traceback.
"""


class DcctError(ValueError):
    """Bad input or a broken file: the message says what is wrong and how to fix it."""

    exit_status = 2
    """What the CLI exits with."""
