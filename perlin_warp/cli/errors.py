"""CLI error types and their exit codes (documented in ``perlin-warp --help``)."""

EXIT_OK = 0
EXIT_FAILURE = 1  # the command could not do its work: bad input file, unwritable output, ...
EXIT_USAGE = 2  # the command line itself is wrong: unknown option, bad option value


class CliError(Exception):
    """An expected failure: one line on stderr, exit code ``EXIT_FAILURE``."""

    exit_code = EXIT_FAILURE


class UsageError(CliError):
    """A bad command line: one line on stderr, exit code ``EXIT_USAGE``."""

    exit_code = EXIT_USAGE
