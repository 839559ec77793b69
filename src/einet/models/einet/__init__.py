"""EINet and its ablations in the registry: `einet`, `einet_rl` (no depth supervision), `einet_rc` (no
appearance rendering); and our EINet+ (`einet_plus`: EINet with a learned appearance path, appearance.py) with
its ablation `einet_plus_ra` (the path removed, which is EINet parameter for parameter). Presets `paper`,
`cpu` and `tiny`; `pretrained=True` loads ImageNet encoder weights (which needs them in torch's cache: nothing
is downloaded in tests)."""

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



@register_model
def einet_plus(preset: str = "paper", **overrides) -> EINet:
    return EINet(einet_config(preset, appearance_path=True, **overrides))


@register_model
def einet_plus_ra(preset: str = "paper", **overrides) -> EINet:
    return EINet(einet_config(preset, appearance_path=False, **overrides))


__all__ = ["EINet", "EINetConfig", "einet_config"]
