"""The one exception type that the command line turns into a single clear line, and how to quote
another library's error in it."""


class UserError(Exception):
    """Something the user can fix: a bad option, a missing file, a port in use.

    The message says what went wrong and what to do about it. The command line prints it as one
    line and exits with status 2; library callers can catch it like any other exception.
    """


def one_line(error: BaseException, limit: int = 200) -> str:
    """``error``'s message on one line and cut to ``limit`` characters (torch's, SB3's and pyarrow's
    run to many lines), to quote in a :class:`UserError`."""
    message = " ".join(str(error).split()) or type(error).__name__
    return message if len(message) <= limit else message[: limit - 3] + "..."
