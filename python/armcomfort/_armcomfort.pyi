"""Types of the extension module (the Rust side of armcomfort; use the package's API)."""

from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np
import numpy.typing as npt

DEFAULTS: Dict[str, Any]
VERSION: str

def solve(
    name: str,
    names: Sequence[str],
    times: npt.NDArray[np.float64],
    positions: npt.NDArray[np.float64],
    time_ns: Optional[npt.NDArray[np.int64]] = None,
    log_time_ns: Optional[npt.NDArray[np.int64]] = None,
    options: Optional[Dict[str, Any]] = None,
) -> Dict[str, Any]: ...
def read_markers(
    path: str, channel: Optional[str] = None, strip_prefix: bool = False
) -> Dict[str, Any]: ...
def convert_file(
    input: str, output: str, options: Optional[Dict[str, Any]] = None
) -> Dict[str, Any]: ...
def import_markers(
    input: str,
    output: str,
    strip_prefix: bool = False,
    json: bool = False,
    compression: Optional[str] = None,
    force: bool = False,
) -> Dict[str, Any]: ...
# A file with both arms: the first arm's dict, with "arms" the list of every arm's dict.
def load(path: str) -> Dict[str, Any]: ...
def cli_main(argv: List[str]) -> int: ...
def _panic_for_test(message: str) -> None: ...

class Stream:
    def __init__(
        self,
        names: Sequence[str],
        calibration: int,
        options: Optional[Dict[str, Any]] = None,
        name: Optional[str] = None,
    ) -> None: ...
    @property
    def calibrated(self) -> bool: ...
    def push(
        self, time: float, positions: npt.NDArray[np.float64], time_ns: Optional[int] = None
    ) -> None: ...
    def take(self) -> List[Tuple[int, Dict[str, Any]]]: ...
    def flush(self) -> Tuple[List[Tuple[int, Dict[str, Any]]], Dict[str, Any]]: ...
