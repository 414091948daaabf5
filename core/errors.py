"""The one exception type that means "the user asked for something we cannot do".

The CLI turns it into a one-line message and exit code 2; anything else is a bug
and keeps its traceback.
"""


class PrimerError(Exception):
    """Bad input or an unusable workspace, explained in words a user can act on."""
