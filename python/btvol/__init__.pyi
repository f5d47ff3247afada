"""Type hints of the btvol module (see btvol/__init__.py for the documentation)."""

from os import PathLike
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

__version__: str
defaults: Dict[str, Any]

class FormatError(ValueError): ...
class Cancelled(Exception): ...

Progress = Optional[Callable[[float], Optional[bool]]]

Level = Union[float, Tuple[float, Tuple[float, float, float]], Tuple[float, Tuple[float, float, float], float]]

class BtVolume:
    @property
    def info(self) -> Dict[str, Any]: ...
    def value(self, points: npt.ArrayLike) -> npt.NDArray[np.float64]: ...
    def value_gradient(
        self, points: npt.ArrayLike
    ) -> Tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]: ...
    def save(self, path: Union[str, PathLike[str]], progress: Progress = ..., store: str = ...) -> None: ...
    def render(
        self,
        levels: Union[Level, Sequence[Level]],
        size: Tuple[int, int] = ...,
        *,
        view: Sequence[float] = ...,
        up: Optional[Sequence[float]] = ...,
        perspective: bool = ...,
        zoom: float = ...,
        background: Optional[Sequence[float]] = ...,
        supersample: int = ...,
        progress: Progress = ...,
    ) -> Tuple[npt.NDArray[np.uint8], npt.NDArray[np.float32]]: ...
    def mesh(
        self,
        iso: Union[float, Sequence[float]],
        subdivisions: Optional[int] = ...,
        *,
        progress: Progress = ...,
    ) -> Tuple[npt.NDArray[np.float64], npt.NDArray[np.uint32], npt.NDArray[np.float64]]: ...
    def sample_surface(
        self,
        iso: float,
        n: int,
        *,
        seed: int = ...,
        subdivisions: Optional[int] = ...,
        progress: Progress = ...,
    ) -> Tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]: ...
    def to_vtk(
        self,
        iso: Union[float, Sequence[float]],
        subdivisions: Optional[int] = ...,
        *,
        progress: Progress = ...,
    ) -> Any: ...
    def to_pyvista(
        self,
        iso: Union[float, Sequence[float]],
        subdivisions: Optional[int] = ...,
        *,
        progress: Progress = ...,
    ) -> Any: ...

def convolve(
    data: Any,
    spacing: Sequence[float] = ...,
    origin: Sequence[float] = ...,
    direction: Optional[Sequence[Sequence[float]]] = ...,
    *,
    kernel: Optional[str] = ...,
    fit: Optional[str] = ...,
    refinement: Optional[int] = ...,
    boundary: str = ...,
    precision: str = ...,
    storage: str = ...,
    sigma: Optional[float] = ...,
    radius: Optional[int] = ...,
    b: Optional[float] = ...,
    c: Optional[float] = ...,
    array: Optional[str] = ...,
    progress: Progress = ...,
) -> BtVolume: ...
def load(path: Union[str, PathLike[str]], progress: Progress = ...) -> BtVolume: ...
