"""Model inputs: frame sources (the cache, live sensor files) and the pipeline that batches them in workers."""

from ..machine import default_workers
from .pipeline import FrameDataset, TupleDataset, frame_loader, tuple_loader
from .raw import frame_batch
from .sources import CachedFrames, FrameSource, collate

__all__ = ["CachedFrames", "FrameDataset", "FrameSource", "TupleDataset", "collate",
           "default_workers", "frame_batch", "frame_loader", "tuple_loader"]
