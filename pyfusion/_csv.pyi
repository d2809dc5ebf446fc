from typing import List, Optional, Tuple

import numpy as np
from numpy.typing import NDArray

OK: int
E_FIELDS: int
E_NUMBER: int
E_QUOTE: int

def to_double(token: bytes) -> Optional[float]: ...
def parse(buf: bytes, pos: int, end: int, delim: int, colmap: NDArray[np.int32],
          out: NDArray[np.float64], lines_out: NDArray[np.int64], row: int,
          line: int) -> Tuple[int, int, int, int, int, int]: ...

class Formatter:
    def format(self, columns: List[NDArray[np.float64]], kinds: bytes, precs: NDArray[np.int32],
               n: int, delim: int = ...) -> memoryview: ...

def format_rows(columns: List[NDArray[np.float64]], kinds: bytes, precs: NDArray[np.int32],
                n: int, delim: int = ...) -> bytes: ...
