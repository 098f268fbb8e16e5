"""Networks: ensembles of independent MLPs (one batched matmul per layer for all members, the
forward and backward written out so that an update needs no autograd), the actor and critic
factories, Adam (:class:`FusedAdam`), the critics' squared-TD step, soft target updates and
the actor's NumPy export."""

from __future__ import annotations

import dataclasses
import math

import torch
from torch import nn
from torch.optim import optimizer as _optimizer

from usvauv_mj.policies.actors import NumpyActor, load_actor, save_actor

from .config import Config, n_members

GREEDY_TARGET_FRAME_ACTION = (0.96, 0.0)
"""The greedy policy in the target frame at 98 % of V_max (0.96 = tanh(1.95): a saturated
1.0 would leave no gradient for the speed), the start of a greedy-initialised actor and
the prior of ``optim.prior = greedy``."""

__all__ = ["EnsembleLinear", "EnsembleMLP", "FusedAdam", "make_actor", "make_critic",
           "make_optimizer", "soft_update", "set_grads", "step_on", "td_step", "critic_input",
           "mlp_forward", "mlp_backward", "plan_forward", "plan_backward", "actor_weights",
           "numpy_actor", "export_actor", "load_actor_weights"]


NARROW = 8
"""A batched product whose result has fewer columns than this is computed transposed,
``(b^T a^T)^T``: MKL's batched GEMM (one thread, a 2-core AMD EPYC) is several times slower
for a narrow result, e.g. a critic's last layer (4, 64, 128) @ (4, 128, 1), than for the same
product transposed (``python -m training.bench_train`` times both); products with >= 16
columns ran as fast either way."""


def _bmm(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """``a @ b`` for (E, M, K) @ (E, K, N), narrow results computed transposed (:data:`NARROW`)."""
    if b.shape[-1] < NARROW <= a.shape[-2]:
        return torch.bmm(b.mT, a.mT).mT
    return torch.bmm(a, b)


def _linear(x: torch.Tensor, w: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """``x @ w + b`` for x (E, B, in), w (E, in, out), b (E, 1, out), in one baddbmm."""
    if w.shape[-1] < NARROW <= x.shape[-2]:
        return torch.baddbmm(b.mT, w.mT, x.mT).mT
    return torch.baddbmm(b, x, w)


def mlp_forward(x: torch.Tensor, params: tuple) -> tuple[torch.Tensor, list]:
    """The ReLU MLP on ``params`` (w0, b0, w1, b1, ...) without autograd: its output and the
    input of each layer (what :func:`mlp_backward` needs)."""
    inputs, last = [], len(params) // 2 - 1
    for i in range(last + 1):
        inputs.append(x)
        x = _linear(x, params[2 * i], params[2 * i + 1])
        if i < last:
            x = x.relu_()
    return x, inputs


def mlp_backward(inputs: list, params: tuple, dy: torch.Tensor, weights: bool = True,
                 input_grad: bool = False, input_cols: slice | None = None):
    """The gradients of :func:`mlp_forward`, written out: per layer the weight gradient
    ``h^T dy``, the bias gradient ``Σ_B dy`` and the input gradient ``dy W^T`` (one output
    column: a broadcast multiply), masked by the previous layer's ReLU; each product in its
    fast orientation (:data:`NARROW`).

    Args:
        inputs: the layer inputs returned by :func:`mlp_forward`.
        params: the same (w0, b0, w1, b1, ...).
        dy: the gradient of the output (E, B, out).
        weights: compute the parameter gradients (False: a critic read as a constant).
        input_grad: compute the gradient of the input.
        input_cols: only these columns of the input gradient (e.g. the action of a critic's
            [obs, act]).

    Returns:
        (list of the gradients of ``params`` or None, the input gradient or None).
    """
    n = len(inputs)
    grads = [None] * (2 * n) if weights else None
    dx = None
    for i in range(n - 1, -1, -1):
        h, w = inputs[i], params[2 * i]
        if weights:
            gw = _bmm(h.mT, dy)
            grads[2 * i] = gw if gw.is_contiguous() else gw.contiguous()
            grads[2 * i + 1] = dy.sum(1, keepdim=True)
        if i == 0:
            if input_grad:
                wt = w.mT if input_cols is None else w[:, input_cols].mT
                dx = dy * wt if w.shape[-1] == 1 else _bmm(dy, wt)
            break
        # one output column: the input gradient is an outer product, a broadcast multiply;
        # then through the previous layer's ReLU (its output h > 0 where it was active)
        dh = dy * w.mT if w.shape[-1] == 1 else _bmm(dy, w.mT)
        dy = torch.ops.aten.threshold_backward(dh, h, 0.0)
    return grads, dx


_THRESHOLD_BACKWARD_INTO = torch.ops.aten.threshold_backward.grad_input


def _layer_plan(params: tuple, input_cols: slice | None = None) -> tuple:
    """``(layers, rows)`` of ``params`` (w0, b0, w1, b1, ...): per layer ``(w, b, w^T, b^T,
    in, out)``, the views :func:`mlp_forward` and :func:`mlp_backward` make on every call,
    made once (the optimiser and the target updates change the parameters in place, so the
    views stay current), and the layer's widths; ``rows``: the first layer's rows of the
    input columns ``input_cols``, ``w0[:, input_cols]`` (what the gradient of those columns
    is multiplied by, transposed), or None."""
    layers = tuple((w, b, w.mT, b.mT, w.shape[-2], w.shape[-1])
                   for w, b in zip(params[0::2], params[1::2], strict=True))
    return layers, (None if input_cols is None else params[0][:, input_cols])


def plan_forward(x: torch.Tensor, plan: tuple, keep: bool = True) -> tuple:
    """:func:`mlp_forward` on a :meth:`EnsembleMLP.plan` (the same products on the same
    operands, hence the same result bit for bit) without re-making the parameter views;
    ``keep=False`` (a target network) keeps no layer inputs (returns an empty list)."""
    inputs = []
    layers = plan[0]
    last = len(layers) - 1
    tall = x.shape[-2] >= NARROW  # a batch shorter than NARROW: every product untransposed
    for i, (w, b, wt, bt, _, out) in enumerate(layers):
        if keep:
            inputs.append(x)
        x = torch.baddbmm(bt, wt, x.mT).mT if out < NARROW and tall else torch.baddbmm(b, x, w)
        if i < last:
            x = x.relu_()
    return x, inputs


def plan_backward(inputs: list, plan: tuple, dy: torch.Tensor, weights: bool = True,
                  input_grad: bool = False):
    """:func:`mlp_backward` on a :meth:`EnsembleMLP.plan` (the same products on the same
    operands, hence the same gradients bit for bit) without re-making the parameter views.
    ``input_grad``: the gradient of the plan's input columns (a plan made with
    ``input_cols``), else of nothing."""
    n = len(inputs)
    layers, rows = plan
    grads = [None] * (2 * n) if weights else None
    dx = None
    tall = dy.shape[-2] >= NARROW  # the batch
    for i in range(n - 1, -1, -1):
        h = inputs[i]
        w, _, wt, _, fan_in, out = layers[i]
        if weights:
            # _bmm(h^T, dy): dy narrower than NARROW (and h^T tall enough) runs transposed,
            # bmm(dy^T, (h^T)^T), and (h^T)^T is h itself
            if out < NARROW <= fan_in:
                gw = torch.bmm(dy.mT, h).mT
                grads[2 * i] = gw if gw.is_contiguous() else gw.contiguous()
            else:
                grads[2 * i] = torch.bmm(h.mT, dy)
            grads[2 * i + 1] = dy.sum(1, keepdim=True)
        if i == 0:
            if input_grad:  # _bmm(dy, rows^T)
                if out == 1:
                    dx = dy * rows.mT
                elif rows.shape[-2] < NARROW and tall:
                    dx = torch.bmm(rows, dy.mT).mT
                else:
                    dx = torch.bmm(dy, rows.mT)
            break
        if out == 1:
            dh = dy * wt
        elif fan_in < NARROW and tall:
            dh = torch.bmm(w, dy.mT).mT
        else:
            dh = torch.bmm(dy, wt)
        # threshold_backward into dh itself (a fresh tensor): the same kernel, no new buffer;
        # a transposed dh or h (a narrow layer) as mlp_backward does: its result's layout
        # (which the next products' orientation depends on) follows both
        dy = (_THRESHOLD_BACKWARD_INTO(dh, h, 0.0, grad_input=dh)
              if dh.is_contiguous() and h.is_contiguous()
              else torch.ops.aten.threshold_backward(dh, h, 0.0))
    return grads, dx


class _EnsembleMLPFunction(torch.autograd.Function):
    """The ensemble MLP as one autograd node (:func:`mlp_forward`, :func:`mlp_backward`),
    which skips the weight gradients of weights that do not require them (a critic inside
    the actor's loss) and the input gradient of an input that does not."""

    @staticmethod
    def forward(ctx, x, *params):
        y, inputs = mlp_forward(x, params)
        ctx.save_for_backward(*inputs, *params)
        return y

    @staticmethod
    def backward(ctx, dy):
        saved = ctx.saved_tensors
        n = len(saved) // 3
        need = ctx.needs_input_grad
        grads, dx = mlp_backward(saved[:n], saved[n:], dy, weights=any(need[1:]),
                                 input_grad=need[0])
        return (dx, *(grads if grads is not None else [None] * (2 * n)))


class EnsembleLinear(nn.Module):
    """``members`` independent linear layers: x (E, B, in) -> (E, B, out) in one baddbmm."""

    def __init__(self, members: int, in_features: int, out_features: int) -> None:
        super().__init__()
        self.weight = nn.Parameter(torch.empty(members, in_features, out_features))
        self.bias = nn.Parameter(torch.empty(members, 1, out_features))
        bound = 1.0 / math.sqrt(in_features)  # nn.Linear's default initialisation
        nn.init.uniform_(self.weight, -bound, bound)
        nn.init.uniform_(self.bias, -bound, bound)

    def forward(self, x: torch.Tensor, sl: slice | None = None) -> torch.Tensor:
        w, b = (self.weight, self.bias) if sl is None else (self.weight[sl], self.bias[sl])
        return _linear(x, w, b)


class EnsembleMLP(nn.Module):
    """ReLU MLP ensemble: x (E, B, in) -> (E, B, out), one batched product per layer for all
    members (member e of the input feeds member e of the network).

    ``forward(x, sl)`` evaluates only the members in slice ``sl``; ``frozen=True`` treats the
    weights as constants (no weight gradients: a critic inside the actor's loss), the input
    still differentiable. Under ``torch.no_grad`` (targets) nothing is recorded.
    """

    def __init__(self, members: int, in_features: int, hidden: list, out_features: int):
        super().__init__()
        sizes = [in_features, *hidden, out_features]
        self.members = members
        self.layers = nn.ModuleList(EnsembleLinear(members, a, b)
                                    for a, b in zip(sizes[:-1], sizes[1:], strict=True))
        self._params: tuple | None = None
        self._sliced: dict | None = None
        self._plans: dict | None = None

    def flat_parameters(self) -> tuple:
        """(w0, b0, w1, b1, ...): the same tensors as ``parameters()``, in layer order."""
        if self._params is None:
            self._params = tuple(t for layer in self.layers for t in (layer.weight, layer.bias))
        return self._params

    def forward(self, x: torch.Tensor, sl: slice | None = None,
                frozen: bool = False) -> torch.Tensor:
        params = self.flat_parameters() if sl is None else tuple(
            p[sl] for p in self.flat_parameters())
        if frozen:
            params = tuple(p.detach() for p in params)
        if torch.is_grad_enabled() and (x.requires_grad or not frozen):
            return _EnsembleMLPFunction.apply(x, *params)
        with torch.no_grad():
            return mlp_forward(x, params)[0]

    def members_parameters(self, sl: slice | None = None) -> tuple:
        """:meth:`flat_parameters` of the members in ``sl`` (views, made once: the optimiser
        updates the parameters in place)."""
        if sl is None:
            return self.flat_parameters()
        key = (sl.start, sl.stop)
        if self._sliced is None:
            self._sliced = {}
        if key not in self._sliced:
            with torch.no_grad():
                self._sliced[key] = tuple(p[sl] for p in self.flat_parameters())
        return self._sliced[key]

    def plan(self, sl: slice | None = None, input_cols: slice | None = None) -> tuple:
        """The layer views of the members in ``sl`` for :func:`plan_forward` and
        :func:`plan_backward` (``input_cols``: with the first layer's rows of those input
        columns, for an input gradient), made once."""
        key = (None if sl is None else (sl.start, sl.stop),
               None if input_cols is None else (input_cols.start, input_cols.stop))
        if self._plans is None:
            self._plans = {}
        if key not in self._plans:
            with torch.no_grad():
                self._plans[key] = _layer_plan(self.members_parameters(sl), input_cols)
        return self._plans[key]

    def forward_cached(self, x: torch.Tensor, sl: slice | None = None) -> tuple:
        """The output without autograd (call under ``torch.no_grad()``) and what
        :meth:`backward_cached` needs."""
        if torch.is_grad_enabled():
            raise RuntimeError("EnsembleMLP.forward_cached runs under torch.no_grad()")
        params = self.members_parameters(sl)
        y, inputs = mlp_forward(x, params)
        return y, (inputs, params)

    @staticmethod
    def backward_cached(cache: tuple, dy: torch.Tensor, **kwargs):
        """:func:`mlp_backward` on the cache of :meth:`forward_cached` (under
        ``torch.no_grad()``): (the parameter gradients in ``flat_parameters`` order, or None;
        the input gradient, or None)."""
        return mlp_backward(*cache, dy, **kwargs)

    def _apply(self, fn, *args, **kwargs):  # .to() / .float() may replace the tensors
        self._params = self._sliced = self._plans = None
        return super()._apply(fn, *args, **kwargs)

    def __getstate__(self) -> dict:
        """A copy or pickle without the caches of views (a copied view would no longer be a
        view of the copy's parameters); the copy makes its own on first use."""
        state = super().__getstate__()
        state["_params"] = state["_sliced"] = state["_plans"] = None
        return state


def make_actor(cfg: Config, obs_dim: int) -> EnsembleMLP:
    """One actor per agent: (N, B, D) -> (N, B, 2) pre-tanh (SAC: (N, B, 4) mean, log_std)."""
    out = 4 if cfg.algorithm == "sac" else 2
    actor = EnsembleMLP(n_members(cfg), obs_dim, list(cfg.network.actor_hidden), out)
    if cfg.network.actor_init == "greedy":
        with torch.no_grad():
            last = actor.layers[-1]
            last.weight.zero_()
            last.bias.zero_()
            last.bias[..., 0] = math.atanh(GREEDY_TARGET_FRAME_ACTION[0])
    elif cfg.network.actor_init != "default":
        load_actor_weights(actor, cfg, cfg.network.actor_init)
    return actor


def load_actor_weights(actor: EnsembleMLP, cfg: Config, path: str) -> None:
    """Starts ``actor`` from an exported actor (``network.actor_init = PATH.npz``): a warm
    start, e.g. a curriculum over N that fine-tunes an actor trained at another team size.

    Raises:
        ValueError: the file is not an exported actor, or it does not fit this run (algorithm,
            members, observation, action frame or layer sizes); the message names both.
    """
    try:
        na = load_actor(path)
    except FileNotFoundError:
        raise ValueError(f"network.actor_init = {path!r}: no such file") from None
    have = dict(algorithm=na.meta.get("algorithm"), observation=na.observation,
                action_frame=na.action_frame)
    want = dict(algorithm=cfg.algorithm, observation=cfg.env.observation,
                action_frame=cfg.env.action_frame)
    for key, v in want.items():
        if (got := have[key]) != v:
            raise ValueError(f"network.actor_init = {path!r}: its {key} is {got!r}; this run "
                             f"expects {v!r}")
    shapes = [tuple(layer.weight.shape) for layer in actor.layers]
    got = [w.shape for w, _ in na.weights]
    if got != shapes:
        raise ValueError(f"network.actor_init = {path!r}: its layers (members, in, out) are "
                         f"{got}; this run's actor has {shapes} (network.shared, "
                         "env.n_auvs, env.observation and network.actor_hidden must match)")
    with torch.no_grad():
        for layer, (w, b) in zip(actor.layers, na.weights, strict=True):
            layer.weight.copy_(torch.as_tensor(w, dtype=layer.weight.dtype))
            layer.bias.copy_(torch.as_tensor(b, dtype=layer.bias.dtype)[:, None, :])


def make_critic(cfg: Config, obs_dim: int) -> EnsembleMLP:
    """Q-networks Q(s_k, a_k) of every agent, members ordered critic-major: member c·N + k is
    critic c of agent k (TD3/SAC: twin critics, DDPG: one)."""
    n_critics = 1 if cfg.algorithm == "ddpg" else 2
    return EnsembleMLP(n_critics * n_members(cfg), obs_dim + 2,
                       list(cfg.network.critic_hidden), 1)


_NONE_TYPE = type(None)


def _step_hooks(opt: torch.optim.Optimizer) -> bool:
    """Whether any optimizer step hook (global or ``opt``'s) is registered."""
    return bool(opt._optimizer_step_pre_hooks or opt._optimizer_step_post_hooks
                or _optimizer._global_optimizer_pre_hooks
                or _optimizer._global_optimizer_post_hooks)


class FusedAdam(torch.optim.Adam):
    """``torch.optim.Adam(fused=True)`` without its per-step Python bookkeeping.

    From the second step on, ``step()`` calls the same fused kernel (``torch._fused_adam_``,
    what ``torch.optim.Adam`` calls) on lists cached at the first step instead of rebuilding
    them from the state and regrouping them by device, increments all the step counts in one
    op, and skips torch.optim's step wrapper (hooks, profiler range) while no step hook is
    registered: ~35 µs per step here. Its state and ``state_dict`` are Adam's, so checkpoints
    load into either; the result equals ``torch.optim.Adam(fused=True)`` bit for bit (tested).
    Anything the cached path does not cover (a closure, a step hook, a parameter without a
    gradient, several groups, amsgrad, AdamW, a tensor lr) takes Adam's own ``step`` with
    torch.optim's wrapper.
    """

    def __init__(self, params, lr: float) -> None:
        super().__init__(params, lr=lr, fused=True)
        self._cache: tuple | None = None

    def step(self, closure=None):
        cache = self._cache
        if closure is None and cache is not None and not _step_hooks(self):
            params, exp_avgs, exp_avg_sqs, steps, all_steps = cache
            grads = [p.grad for p in params]
            if _NONE_TYPE not in map(type, grads):  # every parameter has a gradient
                group = self.param_groups[0]
                beta1, beta2 = group["betas"]
                grad_mode = torch.is_grad_enabled()
                if grad_mode:  # torch.no_grad()'s switch, without its wrapper
                    torch._C._set_grad_enabled(False)
                try:
                    all_steps.add_(1)  # every parameter's step count, in one op
                    torch._fused_adam_(params, grads, exp_avgs, exp_avg_sqs, [], steps,
                                       amsgrad=False, lr=group["lr"], beta1=beta1,
                                       beta2=beta2, weight_decay=group["weight_decay"],
                                       eps=group["eps"], maximize=group["maximize"],
                                       grad_scale=None, found_inf=None)
                finally:
                    if grad_mode:
                        torch._C._set_grad_enabled(True)
                return None
        adam_step = torch.optim.Adam.step  # torch.optim wraps it at an Adam's first __init__
        if not getattr(adam_step, "hooked", False):
            adam_step = torch.optim.Optimizer.profile_hook_step(adam_step)
        loss = adam_step(self, closure)
        self._cache = self._lists()
        return loss

    step.hooked = True  # torch.optim must not wrap this step: its slow path is wrapped above

    def _lists(self) -> tuple | None:
        if len(self.param_groups) != 1 or getattr(self, "grad_scale", None) is not None \
                or getattr(self, "found_inf", None) is not None:
            return None
        group = self.param_groups[0]
        if (not group["fused"] or group["amsgrad"] or group["capturable"]
                or group["differentiable"] or group["decoupled_weight_decay"]
                or torch.is_tensor(group["lr"])):
            return None
        params = list(group["params"])
        states = [self.state.get(p, {}) for p in params]
        if not all("step" in s and "exp_avg" in s and "exp_avg_sq" in s for s in states):
            return None
        # the step counts (0-d tensors) become views of one vector, incremented in one op
        # (foreach on CPU is a loop of three ops per tensor); each stays its parameter's own
        all_steps = torch.stack([s["step"] for s in states])
        for i, s in enumerate(states):
            s["step"] = all_steps[i]
        return (params, [s["exp_avg"] for s in states], [s["exp_avg_sq"] for s in states],
                [s["step"] for s in states], all_steps)

    def load_state_dict(self, state_dict) -> None:
        super().load_state_dict(state_dict)
        self._cache = None

    def __setstate__(self, state) -> None:  # a copy or unpickled: its lists made anew
        super().__setstate__(state)
        self._cache = None

    def add_param_group(self, param_group) -> None:
        super().add_param_group(param_group)
        self._cache = None


def make_optimizer(params, lr: float, cfg: Config) -> torch.optim.Adam:
    """Adam; with ``optim.fused_adam`` its fused kernel (:class:`FusedAdam`)."""
    params = list(params)
    if cfg.optim.fused_adam:
        try:
            return FusedAdam(params, lr=lr)
        except (RuntimeError, TypeError):
            pass
    return torch.optim.Adam(params, lr=lr)


def soft_update(target, source, tau: float) -> None:
    """θ' ← τ θ + (1 − τ) θ' for every parameter, in one foreach call; ``target`` and
    ``source`` are modules or lists of tensors (several networks at once)."""
    if isinstance(target, nn.Module):
        target, source = list(target.parameters()), list(source.parameters())
    with torch.no_grad():
        torch._foreach_lerp_(target, source, tau)


def set_grads(params, grads) -> None:
    """``p.grad = g`` for each parameter (what the optimiser's ``step`` reads)."""
    for p, g in zip(params, grads, strict=True):
        p.grad = g


def step_on(opt: torch.optim.Optimizer, loss: torch.Tensor, params) -> None:
    """One step of ``opt`` on the gradient of ``loss`` with respect to ``params`` alone (no
    ``zero_grad``, nothing accumulated into other tensors' ``.grad``)."""
    set_grads(params, torch.autograd.grad(loss, params))
    opt.step()


def td_step(critic: EnsembleMLP, opt: torch.optim.Optimizer, params, x: torch.Tensor,
            y: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """One step of ``opt`` on the squared TD error of the critics, its gradient written out.

    The loss is Σ over critics and agents of the mean over the batch of (Q(x) − y)², so that
    dL/dQ = 2 (Q − y) / B (:meth:`EnsembleMLP.backward_cached`).

    Args:
        critic: the critics, members c·N + k.
        opt: their optimiser; params: ``critic.flat_parameters()``.
        x: the critic input (C·N, B, D + 2) (:func:`critic_input`).
        y: the targets (N, B, 1), shared by the C critics of an agent.

    Returns:
        (the loss, a 0-d tensor; Q (C, N, B, 1)), neither with a graph.
    """
    with torch.no_grad():
        q, cache = critic.forward_cached(x)
        diff = q.view(-1, *y.shape) - y
        flat = diff.view(-1)
        loss = torch.dot(flat, flat) / y.shape[1]
        grads, _ = critic.backward_cached(cache, diff.mul_(2.0 / y.shape[1]).view(q.shape))
    set_grads(params, grads)
    opt.step()
    return loss, q.view(-1, *y.shape)


def critic_input(obs: torch.Tensor, act: torch.Tensor, copies: int) -> torch.Tensor:
    """[obs, act] (N, B, D + 2) for ``copies`` critics per agent: (copies·N, B, D + 2), member
    c·N + k holding agent k's, in one cat of broadcast views (no ``repeat``)."""
    if copies == 1:
        return torch.cat([obs, act], dim=-1)
    shape = (copies, *obs.shape[:-1])
    x = torch.cat([obs.expand(*shape, obs.shape[-1]), act.expand(*shape, act.shape[-1])],
                  dim=-1)
    return x.view(-1, *x.shape[2:])


def actor_weights(actor: EnsembleMLP) -> list[tuple]:
    """A copy of the actor's current layers as NumPy arrays: per layer ``(W (E, in, out),
    b (E, out))``, float32 (what the collector steps with; :class:`NumpyActor` computes in
    float64, to which float32 converts exactly)."""
    with torch.no_grad():
        return [(layer.weight.detach().numpy().copy(),
                 layer.bias.detach().numpy()[:, 0, :].copy()) for layer in actor.layers]


def numpy_actor(actor: EnsembleMLP, cfg: Config) -> NumpyActor:
    """The actor's current weights as a torch-free :class:`NumpyActor`."""
    from usvauv_mj.suite.usv_auv import RewardWeights

    weights = actor_weights(actor)
    head = "tanh_gaussian" if cfg.algorithm == "sac" else "tanh"
    meta = dict(algorithm=cfg.algorithm, n_agents=n_members(cfg), n_auvs=cfg.env.n_auvs,
                sea=cfg.env.sea, usv_planner=cfg.env.usv_planner,
                obs_dim=int(weights[0][0].shape[1]), shared=cfg.network.shared,
                observation=cfg.env.observation, action_frame=cfg.env.action_frame,
                reward=dataclasses.asdict(RewardWeights(**cfg.env.reward)),
                agent=cfg.env.agent)
    if cfg.env.agent == "usv":  # what usvauv_mj.planning.usv_agent.load_usv_actor checks
        meta.update(usv_reward=cfg.env.usv_reward, auv_policy=cfg.env.auv_policy,
                    usv_planner=f"td3_{cfg.env.usv_reward}")
    return NumpyActor(weights, head=head, meta=meta)


def export_actor(actor: EnsembleMLP, cfg: Config, path: str, **meta) -> str:
    """Writes only the actor's weights (``.npz``, loadable by ``usvauv_mj.policies.actors``)."""
    na = numpy_actor(actor, cfg)
    na.meta.update(meta)
    save_actor(path, na)
    return path
