"""The ``coast`` command-line application (click). Thin: parse, call the library, format output.

Each command lives in its own module ``cmd_<name>.py`` exposing ``command`` (a click command or
group); :mod:`coast_vision.cli.main` registers every such module it finds, so adding a command
never edits a shared file.
"""
