"""EINet sizes: the `paper` preset (docs/architecture.md) and a `tiny` one with the same structure."""

from __future__ import annotations

from dataclasses import dataclass, field

from ...errors import EINetError
from ...geometry import LIDAR_RANGE_SPEC, PSEUDO_RANGE_SPEC
from ...spec import PAPER_IMAGE_SIZE
from ..presets import preset_config
from .bev import GRID_CHANNELS

ENCODERS = ("resnet10_half", "resnet10", "resnet18", "resnet34")


@dataclass(frozen=True)
class EINetConfig:
    image_height: int = PAPER_IMAGE_SIZE.height
    image_width: int = PAPER_IMAGE_SIZE.width
    encoder: str = "resnet34"
    pretrained: bool | str = False  # True: torchvision's ImageNet weights; a path: a saved state dict
    cvt_grid: tuple[int, int] = (11, 20)  # every scale is pooled to this per view for the cross-view attention
    cvt_blocks: int = 4  # per scale (SurroundDepth uses 8)
    cvt_heads: int = 8
    decoder_channels: tuple[int, ...] = (16, 32, 64, 128, 256)
    min_depth: float = 0.1
    max_depth: float = 80.0
    pseudo_range_height: int = PSEUDO_RANGE_SPEC.height
    pseudo_fov_deg: tuple[float, float] = (10.0, -30.0)  # (up, down) of the pseudo range image, the LiDAR's
    pseudo_outside: str = "drop"  # camera points outside that field of view: "drop" or "clamp" (edge rows)
    range_width: int = LIDAR_RANGE_SPEC.width  # both range images' columns
    lidar_height: int = LIDAR_RANGE_SPEC.height
    column_pool: int = 1  # >1 pools range-image columns before the OT modules (tiny preset)
    d_model: int = 256
    ot_heads: int = 4
    ot_feedforward: int = 1024
    ot_bias: bool = False  # biases in the OT modules' 1x1 convs (OverlapTransformer's have none)
    cross_blocks: int = 2
    cross_heads: int = 4
    clusters: int = 64
    descriptor_dim: int = 256
    appearance: bool = True  # False: EINet-rC, the LiDAR branch reads the range only
    # The rendered R, G, B as the OT module reads them (docs/learning.md measures both): x rgb_gain (they lie
    # in 0..1 with a spread near 0.13, the range in metres with one near 11); relative: each channel over
    # the frame's mean of it on the points a camera saw, minus 1 (exposure and a colour cast cancel).
    rgb_gain: float = 1.0
    rgb_relative: bool = False
    depth_supervision: bool = True  # False: EINet-rL (lambda_d = 0)
    # EINet+ (einet_plus, our addition): a learned appearance path from one encoder scale into the descriptor.
    appearance_path: bool = False
    appearance_level: int = 1  # the encoder output it reads: 0 the stem, 1..4 layer1..layer4
    appearance_grid: tuple[int, int] = (4, 8)  # cells per view (rows, columns), as the colour layout's
    # EINet+'s fusion levers (late_fusion.py; branches: range, appearance, polar). All off by default.
    polar_branch: bool = False  # the polar height branch (bev.py)
    polar_grid: tuple[int, int] = (20, 60)  # (rings, sectors), as the training-free scan context's
    polar_harmonics: int = 6
    polar_channels: int = 16
    polar_fixed_channels: tuple[str, ...] = GRID_CHANNELS  # the grid channels whose own spectrum it keeps
    fusion: str = "project"  # "project": a projection of the branches' concatenation; "concat": late fusion
    fusion_gate: bool = False  # concat only: a weight per branch and frame from the images' brightness
    # The gate's own loss (x this weight): its weights, normalised, pulled towards the branches that place the
    # query's tuple (softmax of minus each branch's triplet hinge, over the margin): a night frame's gate learns
    # which branch to trust from the branches' errors, not only through the fused descriptor's gradient.
    gate_loss_weight: float = 0.0
    branch_loss_weights: dict = field(default_factory=dict)  # branch -> weight of its own triplet loss
    branch_dropout: dict = field(default_factory=dict)  # branch -> probability it is zeroed for a step
    lr_scale: dict = field(default_factory=dict)  # submodule (camera, appearance_path, ...) -> x learning rate
    # A query frame whose six views' mean luminance (0..1, the images before their normalisation) is below this
    # leaves its appearance part out of its query descriptor (late_fusion.py::dark_query); 0: off.
    dark_query_luminance: float = 0.0
    output_branch: str = ""  # "": the fused descriptor; a branch's name: that branch's alone (evaluation)
    loss_weights: dict = field(default_factory=lambda: {"depth": 0.01, "triplet": 1.0, "reprojection": 0.01})
    depth_reduction: str = "mean"  # L_d over its points: "mean" (the weights' scale) or "sum" (as printed)
    reprojection_reduction: str = "mean"  # L_r over its pixels, likewise
    margin: float = 0.5
    negative_reduction: str = "sum"  # lazy triplet: "sum" over negatives (OT's code) or "max"

    def __post_init__(self):
        if self.encoder not in ENCODERS:
            raise EINetError(f"EINet config: 'encoder' must be one of {', '.join(ENCODERS)}, got {self.encoder!r}")
        if self.image_height % 32 or self.image_width % 32:
            raise EINetError("EINet config: 'image_height' and 'image_width' must be multiples of 32 "
                             f"(the encoder's stride), got {self.image_height} x {self.image_width}")
        for name in ("depth_reduction", "reprojection_reduction"):
            if getattr(self, name) not in ("mean", "sum"):
                raise EINetError(f"EINet config: {name!r} must be mean or sum, got {getattr(self, name)!r}")
        if self.pseudo_outside not in ("clamp", "drop"):
            raise EINetError(f"EINet config: 'pseudo_outside' must be clamp or drop, got {self.pseudo_outside!r}")
        if len(self.pseudo_fov_deg) != 2 or not self.pseudo_fov_deg[0] > self.pseudo_fov_deg[1]:
            raise EINetError(f"EINet config: 'pseudo_fov_deg' must be (up, down) with up > down, got "
                             f"{self.pseudo_fov_deg!r}")
        if not (isinstance(self.rgb_gain, int | float) and self.rgb_gain > 0):
            raise EINetError(f"EINet config: 'rgb_gain' must be a positive number, got {self.rgb_gain!r}")
        if self.appearance_level not in range(5):
            raise EINetError(f"EINet config: 'appearance_level' must be 0 (the stem) to 4 (layer4), got "
                             f"{self.appearance_level!r}")
        if len(self.appearance_grid) != 2 or min(self.appearance_grid) < 1:
            raise EINetError(f"EINet config: 'appearance_grid' must be two positive cell counts, got "
                             f"{self.appearance_grid!r}")
        self._check_fusion()
        if self.negative_reduction not in ("sum", "max"):
            raise EINetError(f"EINet config: 'negative_reduction' must be sum or max, got {self.negative_reduction!r}")


    @property
    def branches(self) -> tuple[str, ...]:
        """The branch descriptors this config makes, in the order they are joined."""
        return ("range", *(["appearance"] if self.appearance_path else []), *(["polar"] if self.polar_branch else []))

    def _check_fusion(self) -> None:
        if self.fusion not in ("project", "concat"):
            raise EINetError(f"EINet config: 'fusion' must be project or concat, got {self.fusion!r}")
        if self.fusion == "project" and (self.polar_branch or self.fusion_gate):
            raise EINetError("EINet config: 'polar_branch' and 'fusion_gate' need fusion='concat' (the projection "
                             "joins the range and appearance descriptors only)")
        if len(self.polar_grid) != 2 or min(self.polar_grid) < 1 or self.polar_harmonics < 1 or \
                self.polar_harmonics > self.polar_grid[1] // 2 + 1:
            raise EINetError(f"EINet config: 'polar_grid' must be two positive counts and 'polar_harmonics' at most "
                             f"sectors // 2 + 1, got {self.polar_grid!r}, {self.polar_harmonics!r}")
        fixed = tuple(self.polar_fixed_channels)
        if not fixed or len(set(fixed)) != len(fixed) or not set(fixed) <= set(GRID_CHANNELS):
            raise EINetError(f"EINet config: 'polar_fixed_channels' must name {' or '.join(GRID_CHANNELS)} or both, "
                             f"once each, got {self.polar_fixed_channels!r}")
        for name in ("branch_loss_weights", "branch_dropout"):
            values = getattr(self, name)
            unknown = sorted(set(values) - set(self.branches))
            if unknown:
                raise EINetError(f"EINet config: {name!r} names {unknown}; this config's branches are "
                                 f"{', '.join(self.branches)}")
            bad = [f"{k}={v!r}" for k, v in values.items() if not (isinstance(v, int | float) and 0 <= v)]
            if bad:
                raise EINetError(f"EINet config: {name!r} values must be numbers >= 0, got {', '.join(bad)}")
        if self.gate_loss_weight < 0 or (self.gate_loss_weight and not self.fusion_gate):
            raise EINetError(f"EINet config: 'gate_loss_weight' must be >= 0 and needs fusion_gate, got "
                             f"{self.gate_loss_weight!r} with fusion_gate={self.fusion_gate}")
        if sum(self.branch_dropout.values()) > 1:
            raise EINetError(f"EINet config: 'branch_dropout' probabilities sum to more than 1: {self.branch_dropout}")
        bad = [f"{k}={v!r}" for k, v in self.lr_scale.items() if not (isinstance(v, int | float) and v > 0)]
        if bad:
            raise EINetError(f"EINet config: 'lr_scale' factors must be positive numbers, got {', '.join(bad)}")
        if not 0 <= self.dark_query_luminance < 1 or (self.dark_query_luminance and (
                self.fusion != "concat" or not self.appearance_path)):
            raise EINetError(f"EINet config: 'dark_query_luminance' must be in [0, 1) and needs fusion='concat' "
                             f"with the appearance path, got {self.dark_query_luminance!r}")
        if self.output_branch and self.output_branch not in self.branches:
            raise EINetError(f"EINet config: 'output_branch' must be one of {', '.join(self.branches)} (or empty), "
                             f"got {self.output_branch!r}")


PRESETS = {
    "paper": EINetConfig(pretrained=True),  # ImageNet ResNet-34, "following SurroundDepth"
    "tiny": EINetConfig(image_height=96, image_width=160, encoder="resnet18", cvt_grid=(3, 5), cvt_blocks=1,
                        cvt_heads=2, decoder_channels=(8, 16, 32, 64, 128), pseudo_range_height=64,
                        column_pool=4, d_model=64, ot_heads=2, ot_feedforward=128, cross_heads=2, clusters=8,
                        descriptor_dim=64),
    # Sized to train on a CPU (the learning study; step costs in docs/learning.md): every module of the
    # paper's structure, with 64 x 32 images, a ResNet-10 encoder at half ResNet-18's widths (one basic block
    # per stage), a lighter decoder, a 32-row pseudo range image and 132 columns. 32 image rows over a
    # camera's ~39 degrees match the pseudo range image's 32 rows over 40, and 64 columns give each of its 132
    # columns over two pixels: larger images cost without adding to what the OT module reads.
    "cpu": EINetConfig(image_height=32, image_width=64, encoder="resnet10_half", cvt_grid=(1, 2), cvt_blocks=1,
                       cvt_heads=2, decoder_channels=(4, 8, 16, 32, 64), pseudo_range_height=32,
                       column_pool=8, d_model=64, ot_heads=2, ot_feedforward=128, cross_heads=2, clusters=8,
                       descriptor_dim=64),
}


def einet_config(preset: str = "paper", **overrides) -> EINetConfig:
    return preset_config("EINet", PRESETS, preset, overrides)
