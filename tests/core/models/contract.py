"""The contract every ``nn.Module`` family of ``sdt_core/models`` keeps (house style rule 24, after diffusers'
``ModelTesterMixin``): on a tiny config, seeded on the CPU, the output has the documented shape, the same seed
gives the same weights and the same output, the weights survive our checkpoint format, and a few optimiser steps
on one batch reduce the loss.

A family's test class inherits :class:`ModelContract` and says how to build the model, its inputs, its output,
its loss, and how the model sits inside the ``SDTModel`` that a checkpoint holds.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
import torch
from torch import nn

from sdt_core.formats.checkpoint import load_model, save_model
from sdt_core.models.sdt import SDTModel

SEED = 0


def seeded(seed: int = SEED) -> torch.Generator:
    """A CPU generator with a fixed seed: every random input of a contract test comes from one."""
    return torch.Generator("cpu").manual_seed(seed)


class ModelContract:
    """Generic contract tests; a subclass fills in the hooks below."""

    steps = 5  # gradient steps of the loss test
    lr = 0.3

    # --- hooks ------------------------------------------------------------------------------------------------

    def make_model(self) -> nn.Module:
        """The tiny model, its weights drawn after ``torch.manual_seed(SEED)``."""
        raise NotImplementedError

    def make_inputs(self, generator: torch.Generator) -> dict[str, Any]:
        raise NotImplementedError

    def forward(self, model: nn.Module, inputs: dict[str, Any]) -> torch.Tensor:
        raise NotImplementedError

    def output_shape(self, inputs: dict[str, Any]) -> tuple[int, ...]:
        raise NotImplementedError

    def loss(self, model: nn.Module, inputs: dict[str, Any]) -> torch.Tensor:
        raise NotImplementedError

    def holder(self, model: nn.Module) -> SDTModel:
        """An ``SDTModel`` carrying ``model``'s weights (what a checkpoint file holds)."""
        raise NotImplementedError

    def part(self, holder: SDTModel) -> nn.Module:
        """The family's module inside a loaded ``SDTModel``."""
        raise NotImplementedError

    # --- the contract -----------------------------------------------------------------------------------------

    @pytest.fixture(autouse=True)
    def _one_thread(self):
        """Tiny models run fastest on one thread; two threads on a loaded 2-core machine spin for seconds."""
        threads = torch.get_num_threads()
        torch.set_num_threads(1)
        yield
        torch.set_num_threads(threads)

    def build(self) -> nn.Module:
        torch.manual_seed(SEED)
        return self.make_model()

    def test_output_shape(self):
        """The output has the documented shape and finite values."""
        model = self.build().eval()
        inputs = self.make_inputs(seeded())
        with torch.no_grad():
            out = self.forward(model, inputs)
        assert tuple(out.shape) == self.output_shape(inputs)
        assert torch.isfinite(out).all()

    def test_determinism(self):
        """The same seed gives the same weights, and the same inputs the same output, run after run."""
        a, b = self.build().eval(), self.build().eval()
        for (name, x), (_, y) in zip(a.state_dict().items(), b.state_dict().items(), strict=True):
            assert torch.equal(x, y), name
        inputs = self.make_inputs(seeded())
        with torch.no_grad():
            first, second, other = self.forward(a, inputs), self.forward(a, inputs), self.forward(b, inputs)
        assert torch.equal(first, second) and torch.equal(first, other)

    def test_checkpoint_round_trip(self, tmp_path: Path):
        """save_model -> load_model keeps every tensor (weights and buffers) and the output, exactly."""
        model = self.build().eval()
        path = save_model(self.holder(model), tmp_path / "tiny.safetensors")
        loaded = self.part(load_model(path)).eval()
        own, back = model.state_dict(), loaded.state_dict()
        assert own.keys() == back.keys()
        for name, value in own.items():
            assert torch.equal(value, back[name]), name
        inputs = self.make_inputs(seeded())
        with torch.no_grad():
            assert torch.equal(self.forward(model, inputs), self.forward(loaded, inputs))

    def test_a_few_steps_reduce_the_loss_on_one_batch(self):
        """Plain gradient descent on one fixed batch: after a few steps the loss is clearly below the first one.

        (Gradient descent by hand: ``torch.optim`` imports ``torch._dynamo``, about 15 s on a loaded 2-core
        machine, which these seconds-long tests need not pay.)
        """
        model = self.build().train()
        inputs = self.make_inputs(seeded())
        params = [p for p in model.parameters() if p.requires_grad]
        losses = []
        for _ in range(self.steps):
            for p in params:
                p.grad = None
            loss = self.loss(model, inputs)
            loss.backward()
            with torch.no_grad():
                for p in params:
                    if p.grad is not None:  # parts the loss does not reach (an SDTModel's pose VAE) stay
                        p -= self.lr * p.grad
            losses.append(float(loss.detach()))
        assert losses[-1] < 0.95 * losses[0], losses
