"""EINet and its ablations in the registry: `einet`, `einet_rl` (no depth supervision), `einet_rc` (no
appearance rendering). Presets `paper` and `tiny`; `pretrained=True` loads ImageNet encoder weights (which
needs them in torch's cache: nothing is downloaded in tests)."""

from ..registry import register_model
from .config import EINetConfig, einet_config
from .model import EINet


@register_model
def einet(preset: str = "paper", **overrides) -> EINet:
    return EINet(einet_config(preset, **overrides))


@register_model
def einet_rl(preset: str = "paper", **overrides) -> EINet:
    return EINet(einet_config(preset, depth_supervision=False, **overrides))


@register_model
def einet_rc(preset: str = "paper", **overrides) -> EINet:
    return EINet(einet_config(preset, appearance=False, **overrides))


__all__ = ["EINet", "EINetConfig", "einet_config"]
