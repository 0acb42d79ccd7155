"""The milling task: product, process and resource together (the seed's PPR model)."""
from __future__ import annotations

from dataclasses import dataclass

from .errors import InputError
from .process import ProcessModel
from .product import ProductModel
from .resource import Resource

__all__ = ["MillingTask"]


@dataclass(frozen=True)
class MillingTask:
    """A robotic milling task: what is milled (product), how (process) and by what (resource)."""

    product: ProductModel
    process: ProcessModel
    resource: Resource
    name: str = ""

    def __post_init__(self):
        for attr, cls in (("product", ProductModel), ("process", ProcessModel), ("resource", Resource)):
            if not isinstance(getattr(self, attr), cls):
                raise InputError(f"task.{attr}", getattr(self, attr), f"must be a {cls.__name__}")
