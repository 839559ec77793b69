"""How EINet+ joins its branch descriptors (our addition; docs/learning.md measures each option).

Branches: `range` (the cross-modal transformer's descriptor of the two range images, the paper's EINet),
`appearance` (the learned appearance path) and `polar` (the polar height branch). Trained end to end on one
triplet loss, a fused model leans on whichever branch is easiest to fit and ignores the other (MinkLoc++
calls it the dominating modality problem). The levers here, each a config field:
- `fusion="concat"`: the unit branch descriptors concatenated (late fusion, as MinkLoc++ and MSSPlace),
  instead of today's projection of their concatenation (initialised to their sum);
- `fusion_gate`: a weight per branch and frame from the six images' brightness and contrast (two numbers
  per channel and view): a night frame can turn its appearance down; it starts at 1 for every branch;
  `gate_loss_weight` gives it a loss of its own (loss.py::gate_loss): its normalised weights pulled towards
  the branches that place the frame's tuple;
- `branch_dropout`: at training, a whole branch's descriptor zeroed for the step's batch with a probability
  per branch, so the others must place the frame alone;
- `dark_query_luminance`: a query frame too dark for its cameras (night) is described without its appearance
  part, a rule of retrieval rather than of training. Why on the query side only: against a database of unit
  descriptors, the L2 ranking of a query q is the ranking of q . d, so a query whose appearance part is zero
  (and not renormalised) is ranked by its range and polar parts alone, whatever the database frames' cameras
  saw. Zeroing it on both sides instead gives the dark database frames a different norm (or, renormalised,
  more weight on the parts they share with a dark query), and a night query then finds night frames of other
  places: computed from a trained model's stored branch descriptors, that loses what the rule wins
  (docs/learning.md).
"""

from __future__ import annotations

import torch
from torch import nn

from ...spec import unnormalised


class BrightnessGate(nn.Module):
    """(B, V, 3, H, W) images -> (B, branches) weights in (0, 2), 1 at initialisation."""

    def __init__(self, views: int, branches: int, hidden: int = 16):
        super().__init__()
        self.mlp = nn.Sequential(nn.Linear(views * 6, hidden), nn.ReLU(inplace=True), nn.Linear(hidden, branches))
        nn.init.zeros_(self.mlp[-1].weight)
        nn.init.zeros_(self.mlp[-1].bias)

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        stats = torch.cat([images.mean(dim=(3, 4)), images.std(dim=(3, 4))], 2).flatten(1)
        return 2 * torch.sigmoid(self.mlp(stats))


def drop_one_branch(branches: dict[str, torch.Tensor], dropout: dict[str, float],
                    generator: torch.Generator | None = None) -> dict[str, torch.Tensor]:
    """At most one branch zeroed for the whole batch: branch b with probability dropout[b] (they sum to <= 1,
    so one draw picks which, if any)."""
    draw, edge = float(torch.rand((), generator=generator)), 0.0
    for name in branches:
        edge += dropout.get(name, 0.0)
        if draw < edge:
            return {k: torch.zeros_like(v) if k == name else v for k, v in branches.items()}
    return branches


def concatenate(branches: dict[str, torch.Tensor], weights: torch.Tensor | None = None) -> torch.Tensor:
    """Unit branch descriptors (B, D_b) -> their concatenation, each x its weight (B, branches) if given,
    L2-normalised (a zeroed branch simply adds nothing)."""
    parts = list(branches.values())
    if weights is not None:
        parts = [part * weights[:, i:i + 1] for i, part in enumerate(parts)]
    return nn.functional.normalize(torch.cat(parts, 1), dim=-1)


def frame_luminance(images: torch.Tensor) -> torch.Tensor:
    """(B, V, 3, H, W) ImageNet-normalised images -> (B,) mean luminance (Rec. 601, 0..1) over the views."""
    rgb = unnormalised(images).mean(dim=(1, 3, 4))
    return rgb @ rgb.new_tensor([0.299, 0.587, 0.114])


def dark_query(descriptor: torch.Tensor, branches: dict[str, torch.Tensor], dark: torch.Tensor,
               name: str = "appearance") -> torch.Tensor:
    """The fused (concatenated) descriptor with branch `name`'s part zeroed on the `dark` (B,) frames, the
    other parts kept at their scale (no renormalisation: see the module's docstring)."""
    start = 0
    for branch, part in branches.items():
        if branch == name:
            keep = torch.ones_like(descriptor)
            keep[:, start:start + part.shape[1]] = (~dark).to(descriptor.dtype)[:, None]
            return descriptor * keep
        start += part.shape[1]
    raise KeyError(name)
