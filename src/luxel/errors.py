"""Exceptions raised by luxel.

Every error that a user can cause (bad input files, invalid scenes, bad options) is a
subclass of :class:`LuxelError`, so that the command-line interface can print it as one
clear line and exit non-zero. All of luxel's error classes live here (the stages re-export
the ones they raise). Library messages speak of parameters (``samples=``, ``estimator=``),
never of command-line flags: the CLI words its own messages.

==================  ==============================================================
class               raised for
==================  ==============================================================
SceneError          an invalid scene or frame
ReadError           a file that cannot be read (names the file, line or frame)
CameraError         a degenerate camera
RenderError         an invalid render request
BakeError           invalid bake parameters or inputs
StoreError          a missing, foreign, newer, corrupt or unwritable store
CompressError       invalid input to a compression function
ViewError           a request the viewer's data source cannot answer (+ HTTP status)
StudyError          a study spec, configuration, database request or analysis input
StudyHTTPError      a request the study server refuses (+ HTTP status and reason)
==================  ==============================================================
"""

from __future__ import annotations

from os import PathLike


class LuxelError(Exception):
    """Base class of every error luxel raises on purpose."""


class SceneError(LuxelError, ValueError):
    """A scene or frame is invalid (NaN positions, non-positive radii, length mismatch, ...)."""


class ReadError(LuxelError, ValueError):
    """A file could not be read.

    The message always names the file and, where known, the line (1-based) or the frame
    (0-based) where the problem was found.
    """

    def __init__(
        self,
        path: str | PathLike[str] | None,
        message: str,
        *,
        line: int | None = None,
        frame: int | None = None,
    ) -> None:
        self.path = None if path is None else str(path)
        self.line = line
        self.frame = frame
        self.reason = message
        where = []
        if self.path is not None:
            where.append(self.path)
        if frame is not None:
            where.append(f"frame {frame}")
        if line is not None:
            where.append(f"line {line}")
        prefix = ", ".join(where)
        super().__init__(f"{prefix}: {message}" if prefix else message)


class CameraError(LuxelError, ValueError):
    """A camera is degenerate (eye at the target, up parallel to the view direction, ...)."""


class RenderError(LuxelError, ValueError):
    """A render request is invalid (unknown shading model, bad colours, ...)."""


class BakeError(LuxelError, ValueError):
    """Invalid bake parameters or inputs."""


class StoreError(LuxelError, ValueError):
    """A store is missing, not a luxel store, from a newer luxel, corrupt, or could not be written.

    The message names the store path and, where it applies, the frame.
    """


class CompressError(LuxelError, ValueError):
    """Invalid input to a compression function (empty, NaN, bad sizes, bad options)."""


class ViewError(LuxelError, ValueError):
    """A request the viewer's data source cannot answer (unknown frame, rep, array, ...);
    ``status`` is the HTTP status the server answers with (default 404)."""

    def __init__(self, message: str, status: int = 404) -> None:
        super().__init__(message)
        self.status = status


class StudyError(LuxelError, ValueError):
    """A study spec, configuration, database request or analysis input that cannot be used."""


class StudyHTTPError(Exception):
    """A request the study server refuses with ``status`` and a reason (answered as JSON; not
    a LuxelError: it never reaches the command line)."""

    def __init__(self, status: int, reason: str) -> None:
        super().__init__(reason)
        self.status, self.reason = status, reason
