"""The one exception type that the command line turns into a single clear line."""


class UserError(Exception):
    """Something the user can fix: a bad option, a missing file, a port in use.

    The message says what went wrong and what to do about it. The command line prints it as one
    line and exits with status 2; library callers can catch it like any other exception.
    """
