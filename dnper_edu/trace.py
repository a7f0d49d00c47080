r"""What one update computed, number by number: the *trace* of `dnper_edu.algorithms.Agent.update`, and
the columns in which the notebook stepper and the terminal app's Step tab show it.

`update_trace` turns one update's tensors into NumPy arrays under fixed names. Per sample (shape
``(B,)``, ``B`` the batch size), where the algorithm computes it (``None`` where it does not):

| key | symbol | equation |
|---|---|---|
| ``indices`` | slot $j$ in the buffer | |
| ``ranks`` | $\mathrm{rank}(j)$, 1 = highest priority | |
| ``probabilities`` | $P(j)$ | 12 |
| ``uniforms`` | the stratified draw $u$ that picked the rank | 12 |
| ``weights`` | $W_j$ | 13 |
| ``reward``, ``terminated`` | $r_j$, $d_j$ | |
| ``discount`` | $\gamma (1 - d_j)$ | 3, 8, 9 |
| ``q1_next``, ``q2_next`` | $Q'_i(s'_j, a'_{i,j})$, the target critics at the target actions | 8, 9 |
| ``y1``, ``y2`` | $y_i = r_j + \gamma (1 - d_j) Q'_i$ | 3 / 8, 9 |
| ``y`` | $\min_i y_i$ | 11 |
| ``q1``, ``q2`` | $Q_i(s_j, a_j)$ | |
| ``delta`` | $\sum_i \lvert y_i - Q_i \rvert$ | 10 (7 for one critic) |
| ``priority`` | $p_j$ written back | 14, or $\lvert\delta\rvert + \varepsilon$ |

and per sample and action dimension, shape ``(B, act_dim)``: ``a1_next``, ``a2_next``, the target actions
$a'_i = \mu'(s'_j) + N_{t_i}$ of eq. 8 and 9. Scalars: ``update``, ``algo``, ``beta``, ``gamma``,
``critic_loss`` (eq. 2), ``actor_loss`` (eq. 4, ``None`` when the actor did not move), ``shared_noise``
(True where both critics' target action is one and the same, TD3's single noise draw).

`step_columns` lists the columns an algorithm has, each headed with *that algorithm's* equation: DDPG's
single target is eq. 3 and its error eq. 7, DNPER-DDPG's targets eq. 8 and 9; TD3, which prioritises
nothing, has no column for eq. 10's $\delta$ (its update never uses it). Both viewers render this one table.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    import torch

    from .algorithms import AlgoSpec
    from .replay import Batch


def _array(x: torch.Tensor | np.ndarray | None) -> np.ndarray | None:
    if x is None:
        return None
    return (x.numpy() if hasattr(x, "numpy") else np.asarray(x)).copy()


def update_trace(
    spec: AlgoSpec, update: int, beta: float, gamma: float, batch: Batch, a_next: torch.Tensor,
    q_next: torch.Tensor, y_i: torch.Tensor, y: torch.Tensor, q: torch.Tensor, delta: torch.Tensor,
    priority: np.ndarray | None, critic_loss: float, actor_loss: float | None,
) -> dict[str, Any]:
    r"""Every named intermediate of one update as NumPy arrays (copies). ``a_next`` is ``(K, B, act_dim)``,
    ``q_next``, ``y_i`` and ``q`` are ``(K, B)``; the rest is per sample, ``(B,)``."""
    two = spec.n_critics == 2
    discount = gamma * (1.0 - batch.terminated)
    return {
        "update": update, "algo": spec.name, "beta": beta, "gamma": gamma,
        "shared_noise": two and spec.target_noise and not spec.independent_target_noise,
        "indices": batch.indices.copy(),
        "ranks": _array(batch.ranks), "probabilities": _array(batch.probabilities),
        "uniforms": _array(batch.uniforms), "weights": _array(batch.weights),
        "reward": _array(batch.reward), "terminated": _array(batch.terminated), "discount": _array(discount),
        "a1_next": _array(a_next[0]), "a2_next": _array(a_next[1]) if two else None,
        "q1_next": _array(q_next[0]), "q2_next": _array(q_next[1]) if two else None,
        "y1": _array(y_i[0]), "y2": _array(y_i[1]) if two else None, "y": _array(y),
        "q1": _array(q[0]), "q2": _array(q[1]) if two else None,
        "delta": _array(delta), "priority": _array(priority),
        "critic_loss": critic_loss, "actor_loss": actor_loss,
    }


@dataclass(frozen=True)
class Column:
    """One column of the step table: the trace key it shows and its header."""

    key: str
    symbol: str
    equation: str = ""
    wide: bool = False  # shown only where there is room (the row detail always shows it)

    @property
    def header(self) -> str:
        return f"{self.symbol} {self.equation}".strip()


def step_columns(spec: AlgoSpec) -> list[Column]:
    """The columns of ``spec``'s update, in the order of the computation, with its own equation numbers: the
    TD error where the algorithm has it (eq. 7, DDPG's; eq. 10 only where a priority is made of it)."""
    two, ranked = spec.n_critics == 2, spec.replay == "rank"
    columns = [Column("indices", "slot")]
    if ranked:
        columns += [Column("ranks", "rank"), Column("probabilities", "P", "12"), Column("weights", "W", "13")]
    columns += [Column("reward", "r"), Column("discount", "γ(1-d)", wide=True)]
    if two:
        columns += [Column("q1_next", "Q1'", wide=True), Column("q2_next", "Q2'", wide=True),
                    Column("y1", "y1", "8"), Column("y2", "y2", "9"), Column("y", "y", "11"),
                    Column("q1", "Q1"), Column("q2", "Q2")]
        if spec.priority is not None:
            columns.append(Column("delta", "δ", "10"))
    else:
        columns += [Column("q1_next", "Q'", wide=True), Column("y1", "y", "3"), Column("q1", "Q"),
                    Column("delta", "|δ|", "7")]
    if spec.priority is not None:
        columns.append(Column("priority", "p", "14") if spec.priority == "dnper" else Column("priority", "p=|δ|+ε"))
    return columns


def target_arithmetic(trace: dict[str, Any], i: int, digits: int = 4) -> list[str]:
    r"""Eq. 8 and 9 (eq. 3 for one critic) for sample ``i`` of a trace, with its numbers filled in,
    ``y1 = r + γ(1-d)·Q1' = -8.222 + 0.99 × -52.23 = -59.93``, one line per critic, so that a reader can redo
    it; then the target actions the target critics were evaluated at, ``a1' = +0.5312`` (one ``a'`` for both
    critics where their noise is one draw, TD3's)."""
    lines = []
    r, discount = float(trace["reward"][i]), float(trace["discount"][i])
    two = trace.get("y2") is not None
    for k in (1, 2) if two else (1,):
        name, prime = (f"y{k}", f"Q{k}'") if two else ("y", "Q'")
        lines.append(f"{name} = r + γ(1-d)·{prime} = {r:.{digits}g} + {discount:.{digits}g} × "
                     f"{float(trace[f'q{k}_next'][i]):.{digits}g} = {float(trace[f'y{k}'][i]):.{digits}g}")
    if two and trace.get("shared_noise"):
        a = np.asarray(trace["a1_next"][i], dtype=np.float64)
        shown = ", ".join(f"{x:+.{digits}g}" for x in a)
        lines.append(f"at one target action for both, a' = {shown if a.size == 1 else '(' + shown + ')'} "
                     "(μ'(s') + one clipped noise draw)")
        return lines
    actions = []
    for k in (1, 2) if two else (1,):
        a = np.asarray(trace[f"a{k}_next"][i], dtype=np.float64)
        shown = ", ".join(f"{x:+.{digits}g}" for x in a)
        actions.append(f"a{k if two else ''}' = {shown if a.size == 1 else '(' + shown + ')'}")
    lines.append("at the target actions " + ", ".join(actions) + " (μ'(s') + clipped noise, eq. 8-9)"
                 if trace.get("a2_next") is not None or trace["algo"] in ("td3", "dnper")
                 else "at the target action " + actions[0] + " (μ'(s'), eq. 3)")
    return lines
