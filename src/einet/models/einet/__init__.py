"""EINet and its ablations in the registry: `einet`, `einet_rl` (no depth supervision), `einet_rc` (no
appearance rendering); and our EINet+ (`einet_plus`: EINet with a learned appearance path, appearance.py; its
ablation, the path removed, is `einet` parameter for parameter). Every other variant of these is a config
override or an entry of the one variant table (einet.experiments.variants). Presets `paper`,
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
    return EINet(einet_config(preset, **{"appearance_path": True, **overrides}))  # the path off: EINet


__all__ = ["EINet", "EINetConfig", "einet_config"]
