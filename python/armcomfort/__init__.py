"""armcomfort: comfort-driven inverse kinematics and inverse dynamics of the human arm for
motion-capture recordings, with numpy in and out.

    import armcomfort as ac

    markers = ac.read_markers("session.c3d")         # times (n,), names, positions (n, m, 3) m
    result = ac.solve(markers)                       # same numbers as `armcomfort convert`
    elbow = result.joint("elbow_flexion")
    result.torques[:, elbow], result.capacities[:, elbow], result.dcl_star

Also: :func:`convert` and :func:`import_markers` (the commands as library calls),
:func:`load` (a converted MCAP back into a :class:`Result`), :class:`StreamSolver` (live
data, one frame at a time), :mod:`armcomfort.distributed` (an archive on a Dask cluster).
Errors are :class:`Error` exceptions (:class:`FileNotFoundError`, :class:`OptionError`,
:class:`InputError`, :class:`OutputError`, ...).
"""

from ._armcomfort import VERSION as __version__
from ._core import (
    DEFAULTS,
    FLAGS,
    Markers,
    Result,
    StreamSolver,
    convert,
    import_markers,
    load,
    read_markers,
    solve,
)
from ._errors import (
    Error,
    FileNotFoundError,
    InputError,
    InternalError,
    Interrupted,
    OptionError,
    OutputError,
)

__all__ = [
    "DEFAULTS", "FLAGS", "Markers", "Result", "StreamSolver", "convert", "import_markers",
    "load", "read_markers", "solve", "Error", "FileNotFoundError", "InputError",
    "InternalError", "Interrupted", "OptionError", "OutputError", "__version__",
]
