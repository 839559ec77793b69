"""The paper's baselines in the same framework (docs/baselines.md): camera NetVLAD and MultiRes-NetVLAD,
LiDAR OverlapTransformer and CVTNet, fusion AdaFusion and LCPR. Registry names: netvlad, mrnetvlad, ot,
cvtnet, adafusion, lcpr; presets `paper` (the originals' sizes) and `tiny`."""

from . import adafusion, cvtnet, lcpr, netvlad, overlap_transformer  # noqa: F401  (register on import)
