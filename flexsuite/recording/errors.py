"""What goes wrong when recording: the errors and the warning of `flexsuite.recording`."""

from __future__ import annotations


class RecordingError(RuntimeError):
    """A recording cannot be made as asked (unwritable path, no viewer, misuse of the recorder)."""


class ViewerUnavailableError(RecordingError):
    """`spawn=True` was asked for but no viewer can be shown here, and there is no file to write instead."""


class ViewerFallbackWarning(UserWarning):
    """`spawn=True` was asked for but no viewer can be shown here: the recording goes to the file only."""
