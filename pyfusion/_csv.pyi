# Stub of the extension pyfusion._csv (pyx/_csv.pyx): the CSV reader's and
# writer's loops over bytes, C-contiguous float64 arrays (reading) and 1-D
# numeric arrays of any stride (writing); pyfusion.csvlog is the API.
from typing import Any, List, Optional, Sequence, Tuple, Union

import numpy as np
from numpy.typing import NDArray

OK: int
E_FIELDS: int
E_NUMBER: int
E_QUOTE: int

def to_double(token: bytes) -> Optional[float]: ...
def parse(buf: Union[bytes, bytearray, memoryview], pos: int, end: int, delim: int,
          colmap: NDArray[np.int32], outs: List[NDArray[np.float64]],
          lines_out: NDArray[np.int64], row: int,
          line: int) -> Tuple[int, int, int, int, int, int]: ...

class Formatter:
    """format_rows with a buffer of its own, kept from one call to the next."""

    def __init__(self) -> None: ...
    def format(self, columns: List[NDArray[Any]], kinds: bytes, precs: NDArray[np.int32],
               n: int, delim: int = ...,
               scales: Optional[Sequence[Optional[float]]] = ...) -> memoryview: ...

def format_rows(columns: List[NDArray[Any]], kinds: bytes, precs: NDArray[np.int32],
                n: int, delim: int = ...,
                scales: Optional[Sequence[Optional[float]]] = ...) -> bytes: ...
