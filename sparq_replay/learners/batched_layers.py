"""The batched SAC's layers: K members' stacked weights, one batched matrix product per layer, written as SB3's
``nn.Linear`` + ReLU compute them (forward and input/weight gradients; ``tests/test_batched.py`` compares them step
by step)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import torch
from torch import Tensor


@dataclass
class Layer:
    """One stacked linear layer: ``weight`` [M, out, in], ``bias`` [M, 1, out]."""

    weight: Tensor
    bias: Tensor

    def __call__(self, x: Tensor, detach: bool = False) -> Tensor:
        w, b = (self.weight.detach(), self.bias.detach()) if detach else (self.weight, self.bias)
        if w.shape[1] == 1:
            return _OneOutput.apply(x, w) + b
        return torch.bmm(x, w.transpose(1, 2)).add_(b)


class _OneOutput(torch.autograd.Function):
    """x @ w.T for a one-output layer ([M, B, in] x [M, 1, in] -> [M, B, 1]), bit-equal to ``nn.Linear``.

    Measured with torch 2.13 on one thread: a batched product with a dimension of size 1 (forward N = 1, or the
    weight gradient) takes a different kernel than ``mm`` for M >= 2 and differs from it in the last bits. The
    forward as [M, 1, in] x [M, in, B] and the weight gradient as one ``mm`` per member are bit-equal to SB3's.
    """

    @staticmethod
    def forward(ctx: torch.autograd.function.FunctionCtx, x: Tensor, w: Tensor) -> Tensor:
        ctx.save_for_backward(x, w)
        return torch.bmm(w, x.transpose(1, 2)).transpose(1, 2)

    @staticmethod
    def backward(ctx: torch.autograd.function.FunctionCtx, grad: Tensor) -> tuple[Tensor | None, Tensor | None]:
        x, w = ctx.saved_tensors  # type: ignore[attr-defined]
        # An outer product ([M, B, 1] x [M, 1, in]): one multiply an element, the same bits as any kernel's, and
        # about 6x faster as a broadcast multiply than as a batched product under MKL's COMPATIBLE path (measured).
        grad_x = grad * w if ctx.needs_input_grad[0] else None
        grad_w = None
        if ctx.needs_input_grad[1]:
            grad_w = torch.stack([torch.mm(x[m].t(), grad[m]).t() for m in range(x.shape[0])])
        return grad_x, grad_w


class _LinearReLU(torch.autograd.Function):
    """relu(x @ w.T + b) for a stacked layer, with the backward autograd would run, fused.

    The same products and the same threshold as autograd's (so the same bits), minus its two extra passes over
    the activations: the ReLU is applied in place and its backward masks the incoming gradient in place (that
    gradient is the fresh output of the next layer's product, used by nothing else), and the weight gradient is
    made in its own layout, not transposed and copied.
    """

    @staticmethod
    def forward(ctx: torch.autograd.function.FunctionCtx, x: Tensor, w: Tensor, b: Tensor) -> Tensor:
        # bmm then an in-place bias add: the bits of addmm (which adds the bias to the finished dot product),
        # without baddbmm's copy of the broadcast bias into the output first.
        y = torch.bmm(x, w.transpose(1, 2)).add_(b).relu_()
        ctx.save_for_backward(x, w, y)
        return y

    @staticmethod
    def backward(ctx: torch.autograd.function.FunctionCtx, grad: Tensor) -> tuple[Tensor | None, ...]:
        x, w, y = ctx.saved_tensors  # type: ignore[attr-defined]
        if grad.is_contiguous():
            grad = torch.ops.aten.threshold_backward.grad_input(grad, y, 0, grad_input=grad)
        else:
            grad = torch.ops.aten.threshold_backward(grad, y, 0)
        need = ctx.needs_input_grad
        return (torch.bmm(grad, w) if need[0] else None, torch.bmm(grad.transpose(1, 2), x) if need[1] else None,
                grad.sum(1, keepdim=True) if need[2] else None)


def mlp(layers: Sequence[Layer], x: Tensor, relu_last: bool, detach: bool = False) -> Tensor:
    for j, layer in enumerate(layers):
        if relu_last or j < len(layers) - 1:
            w, b = (layer.weight.detach(), layer.bias.detach()) if detach else (layer.weight, layer.bias)
            x = _LinearReLU.apply(x, w, b)
        else:
            x = layer(x, detach)
    return x


def stack(modules: Sequence[torch.nn.Sequential]) -> list[Layer]:
    """Stack the Linear layers of M equally shaped SB3 MLPs into M-member layers."""
    linears = [[m for m in seq if isinstance(m, torch.nn.Linear)] for seq in modules]
    return [Layer(torch.stack([ls[j].weight.detach() for ls in linears]).clone().requires_grad_(True),
                  torch.stack([ls[j].bias.detach()[None, :] for ls in linears]).clone().requires_grad_(True))
            for j in range(len(linears[0]))]


def params(layers: Sequence[Layer]) -> list[Tensor]:
    return [t for layer in layers for t in (layer.weight, layer.bias)]
