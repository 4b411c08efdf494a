"""Template banks: one learned C-dim vector per training clip.

* template-BP: the table is a parameter trained by back-propagation (initialised to zeros, as the reference),
  regularised by a KL term on the *batch* statistics of the codes.
* template-VAE: the table is the pose VAE's per-clip posterior means, fixed during generator training.
"""

from __future__ import annotations

import torch
from torch import nn


class TemplateBank(nn.Module):
    """A ``(N, C)`` table of templates, or ``(N, C, F)`` frame-wise ones (the ablation of the paper's Table 1).

    ``trainable`` decides whether back-propagation updates it.
    """

    def __init__(self, num_templates: int, dim: int, *, frames: int = 0, trainable: bool = True) -> None:
        super().__init__()
        shape = (num_templates, dim, frames) if frames else (num_templates, dim)
        self.table = nn.Parameter(torch.zeros(shape), requires_grad=trainable)

    @property
    def num_templates(self) -> int:
        return self.table.shape[0]

    @property
    def dim(self) -> int:
        return self.table.shape[1]

    @property
    def frames(self) -> int:
        return self.table.shape[2] if self.table.ndim == 3 else 0

    def forward(self, index: torch.Tensor) -> torch.Tensor:
        """Clip indices ``(B,)`` -> templates ``(B, C)`` (or ``(B, C, F)`` frame-wise)."""
        return self.table[index]


def batch_kl(codes: torch.Tensor) -> torch.Tensor:
    """The reference's template regulariser: KL(N(μ_b, σ²_b) || N(0, 1)) from batch statistics, averaged over C.

    ``codes`` is ``(B, C)`` (frame-wise ``(B, C, F)`` codes count every frame as a sample); μ_b and the unbiased
    σ²_b are taken over the batch. Returns 0 when any dimension has
    zero variance (at the very first step of template-BP every code is still zero), as the reference does.
    """
    if codes.ndim == 3:
        codes = codes.transpose(1, 2).reshape(-1, codes.shape[1])  # (B·F, C)
    if codes.shape[0] < 2:
        return codes.new_zeros(())
    mu = codes.mean(dim=0)
    var = codes.var(dim=0, unbiased=True)
    if bool((var == 0).any()):
        return codes.new_zeros(())
    return 0.5 * torch.mean(-torch.log(var) + mu.pow(2) + var - 1)
