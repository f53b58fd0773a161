"""Type stubs of the mocapdb extension module (python/src/lib.rs)."""

from os import PathLike
from typing import List, Optional, Tuple, Union

import numpy as np
import numpy.typing as npt

_Path = Union[str, "PathLike[str]"]

class Error(Exception):
    """Base class of every error mocapdb raises."""

class QueryError(Error):
    """A statement that does not parse or cannot run: the message points at the column."""

    line: int
    """1-based line of the offending text in the statements given."""
    column: int
    """1-based column (in characters)."""

class DatabaseError(Error):
    """A database that cannot be opened, read or written (missing, damaged, busy, read-only)."""

def open(path: _Path, read_only: bool = False) -> "Database":
    """Opens an existing database file; read_only=True takes no write lock."""

def create(path: _Path) -> "Database":
    """Creates a new database file (an error if it exists)."""

def in_memory() -> "Database":
    """A database held in memory only."""

class Match:
    """One match of a MATCH, in its motion's own frames."""

    motion: str
    start: int
    end: int
    length: int
    start_s: float
    end_s: float
    distance: float
    score: float
    cluster: Optional[int]
    medoid: Optional[bool]
    parts: List[Tuple[str, float]]
    joints: List[Tuple[str, float]]

class ResultSet:
    """The answer of a MATCH: its matches, best first, and what the plan did."""

    set: int
    score_unit: str
    """What a score is, with its unit: the space's (degrees, body heights, ...), or for LCSS
    the share of the clip's frames left unmatched."""
    @property
    def matches(self) -> List[Match]: ...
    @property
    def stats(self) -> dict: ...
    def to_records(self) -> List[dict]:
        """The matches as dicts (rank, motion, start, end, length, start_s, end_s,
        distance, score, cluster, medoid), e.g. for pandas.DataFrame."""
    def to_numpy(self) -> np.ndarray:
        """The matches as a structured array (rank, motion, start, end, length, start_s,
        end_s, distance, score, cluster, medoid; -1 where there is no CLUSTER)."""
    def __len__(self) -> int: ...

class Motion:
    """A stored motion."""

    @property
    def name(self) -> str: ...
    @property
    def fps(self) -> float: ...
    @property
    def frame_count(self) -> int: ...
    @property
    def joints(self) -> List[str]: ...
    @property
    def parents(self) -> List[Optional[int]]: ...
    @property
    def offsets(self) -> List[Tuple[float, float, float]]: ...
    @property
    def channels(self) -> List[str]: ...
    @property
    def curves(self) -> npt.NDArray[np.float32]:
        """Every channel's values, frames x channels, read-only: copied once on first
        access, the same array after (a Fortran-ordered view)."""
    def clip(self, start: int, end: int) -> "Motion":
        """Frames [start, end) as a new, unstored motion named name[start:end]."""
    def features(self, space: str) -> Tuple[List[str], npt.NDArray[np.float32]]:
        """(column names, rows x columns) of angles, rotations, positions or body
        (body rows are at 30 fps)."""

class Database:
    """A database, with a session whose result sets ($1, $last) last as long as it."""

    def import_files(
        self,
        paths: List[_Path],
        *,
        name: Optional[str] = None,
        skip_existing: bool = False,
        replace: bool = False,
        keep_going: bool = False,
        fps: Optional[float] = None,
        asf: Optional[_Path] = None,
        lenient_frames: bool = False,
        store_positions: bool = False,
    ) -> List[str]:
        """Imports BVH/AMC files (directories searched recursively) with the options of
        `mocapdb import`: all or none; returns the names imported (keep_going: each file
        that failed is a warning)."""
    def execute(self, statements: str) -> List[Union[ResultSet, str, List[dict]]]:
        """Runs ';'-separated statements; one result per statement."""
    def query(self, statement: str) -> ResultSet:
        """Runs one MATCH."""
    def names(self) -> List[str]: ...
    def motion(self, name: str) -> Motion: ...
    def __enter__(self) -> "Database": ...
    def __exit__(self, *args: object) -> bool: ...
