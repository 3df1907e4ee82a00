"""User-facing errors: each carries one line that the command line prints as it is."""


class FacesetError(Exception):
    """A failure the user can act on (bad input, missing model, bad parameter).

    The message is a single readable line; the command line prints it without a traceback
    and exits with a non-zero status.
    """


class ModelNotFoundError(FacesetError):
    """No morphable model could be found under the requested name or path."""


class ModelFormatError(FacesetError):
    """A model file or folder exists but does not have the expected layout."""


class ParameterError(FacesetError):
    """A parameter value is outside its allowed range."""


class FacesetWarning(UserWarning):
    """Something the user should know about a run that still goes on; the command line
    prints it as one ``faceset: LABEL: message`` line."""

    label = "note"
