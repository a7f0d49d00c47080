r"""Optimiser steps without the per-call bookkeeping: the same numbers, less time.

Every update calls ``zero_grad`` and ``step`` on two Adam optimisers. On these small networks the
arithmetic of a fused Adam step takes about 35 us, but ``Optimizer.step`` wraps it in a profiler
record, a hook check and a regrouping of the parameters by device and dtype, and
``Optimizer.zero_grad`` in another profiler record: about 90 us per optimiser per update together,
measured before this change (docs/performance.md).

`AdamStep` calls the same fused kernel that ``optimizer.step()`` ends in (``torch._fused_adam_``,
after counting the step, as ``torch.optim.adam._fused_adam`` does for one device and dtype) on the
optimiser's own parameters and state, so its numbers are bit for bit those of ``optimizer.step()``;
the optimiser object stays the owner of the state (checkpoints save and load it as usual). Where
that private kernel is missing (another torch), `AdamStep` falls back to ``optimizer.step()``. A test
(``tests/test_speed_paths.py``) trains with both and compares every weight.
"""

from __future__ import annotations

from collections.abc import Iterable

import torch


def zero_grad(params: Iterable[torch.Tensor]) -> None:
    """``optimizer.zero_grad(set_to_none=True)``: drop the gradients."""
    for p in params:
        p.grad = None


class AdamStep:
    """``optimizer.step()`` of a fused, single-group `torch.optim.Adam`, called directly.

    The first call (the optimiser has no state yet) and any call where a gradient is missing go
    through ``optimizer.step()`` itself. After ``optimizer.load_state_dict`` call `reset`.
    """

    def __init__(self, optimizer: torch.optim.Adam) -> None:
        group = optimizer.param_groups[0]
        assert len(optimizer.param_groups) == 1 and group["fused"], "AdamStep expects one fused parameter group"
        assert not group["amsgrad"] and not group["maximize"] and not group["differentiable"]
        assert not group["decoupled_weight_decay"], "AdamStep is Adam's step, not AdamW's"
        self.optimizer = optimizer
        self.direct = hasattr(torch, "_fused_adam_")
        self.params: list[torch.Tensor] = list(group["params"])
        self._state: tuple[list[torch.Tensor], list[torch.Tensor], list[torch.Tensor]] | None = None

    def reset(self) -> None:
        """Forget the cached state tensors (the optimiser's state was replaced)."""
        self._state = None

    @torch.no_grad()
    def __call__(self) -> None:
        grads = [p.grad for p in self.params]
        if self._state is None or not self.direct or any(g is None for g in grads):
            self.optimizer.step()
            state = self.optimizer.state
            if all(p in state for p in self.params):
                self._state = (
                    [state[p]["exp_avg"] for p in self.params],
                    [state[p]["exp_avg_sq"] for p in self.params],
                    [state[p]["step"] for p in self.params],
                )
            return
        group = self.optimizer.param_groups[0]
        exp_avgs, exp_avg_sqs, steps = self._state
        beta1, beta2 = group["betas"]
        # what torch.optim.adam._fused_adam does for one device and dtype: count the step, then the kernel
        torch._foreach_add_(steps, 1)
        torch._fused_adam_(
            self.params, grads, exp_avgs, exp_avg_sqs, [], steps, amsgrad=False, lr=group["lr"], beta1=beta1,
            beta2=beta2, weight_decay=group["weight_decay"], eps=group["eps"], maximize=False,
            grad_scale=None, found_inf=None,
        )
