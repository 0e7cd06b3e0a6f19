"""Inference-time fusion: BatchNorm folded into the preceding conv / linear layer.

In eval mode a BatchNorm is an affine map per channel, y = s·(x − μ) + β with s = γ/√(σ² + ε),
so ``bn(conv(x))`` equals one conv with weight s·W and bias β − s·μ. The folded weights are
computed on first use and cached; the cache key holds each source tensor's storage pointer and
version counter, so an optimizer step, ``load_state_dict``, ``.to()`` or any other in-place
change of a weight or running statistic recomputes them. The state dict is untouched.

The fused path runs only where it computes the same function as the plain modules: eval mode,
autograd off (``torch.no_grad`` / ``torch.inference_mode``; with autograd on, gradients must reach
the BatchNorm parameters), and not while tracing (ONNX export) or compiling (``torch.compile``
folds on its own). ``fused_inference(False)`` turns it off, e.g. to compare both paths.

On a float32 CPU input in channels-last memory the fused 3×3 convs also keep their folded
weight in oneDNN's own blocked layout (``pack_conv_weight``, cached like the folding) and run
oneDNN's conv with the ReLU fused (``conv_relu``); the plain call re-lays the weight out every
time. The caches never travel: a deep copy or a pickle of a model starts with them empty.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator

import torch
import torch.nn.functional as F
from torch import Tensor, nn

_ENABLED = True


@contextlib.contextmanager
def fused_inference(enabled: bool) -> Iterator[None]:
    """Turn the fused inference path on or off inside the block (process-wide)."""
    global _ENABLED
    previous, _ENABLED = _ENABLED, enabled
    try:
        yield
    finally:
        _ENABLED = previous


def use_fused_path(module: nn.Module) -> bool:
    """Whether ``module`` may run its fused inference path now (see the module docstring)."""
    return (
        _ENABLED
        and not module.training
        and not torch.is_grad_enabled()
        and not torch.jit.is_tracing()
        and not torch.jit.is_scripting()
        and not torch.compiler.is_compiling()
    )


def fold_batch_norm(weight: Tensor, bias: Tensor | None, bn: nn.Module, dim: int = 0):
    """(weight, bias) of the layer that equals ``bn ∘ layer`` in eval mode.

    ``dim``: the output-channel axis of ``weight`` (0 for Linear / Conv2d, 1 for ConvTranspose2d).
    """
    scale = bn.weight * torch.rsqrt(bn.running_var + bn.eps)  # (C,)
    shape = [1] * weight.dim()
    shape[dim] = -1
    folded_weight = weight * scale.view(shape)
    shift = bn.bias - bn.running_mean * scale
    folded_bias = shift if bias is None else shift + bias * scale
    return folded_weight, folded_bias


class DerivedWeights:
    """Cache of tensors derived from parameters / buffers (folded, concatenated, re-laid-out):
    recomputed when a source tensor's storage, version counter, dtype or device changes."""

    def __init__(self) -> None:
        self._key: tuple | None = None
        self._value = None

    def __deepcopy__(self, memo) -> DerivedWeights:  # a copy recomputes on first use
        return type(self)()

    def __getstate__(self) -> dict:
        return {"_key": None, "_value": None}

    def get(self, compute, *sources: Tensor | None, extra: tuple = ()):
        """``compute(*sources)``, from the cache while no source has changed."""
        try:
            key = (
                tuple(
                    None if t is None else (t.data_ptr(), t._version, t.dtype, t.device)
                    for t in sources
                )
                + extra
            )
        except RuntimeError:  # inference tensors (a model built under inference_mode) have
            with torch.no_grad():  # no version counter: nothing safe to cache on
                return compute(*sources)
        if key != self._key:
            with torch.no_grad():
                self._value = compute(*sources)
            self._key = key
        return self._value


class FoldedWeights(DerivedWeights):
    """Cache of one layer's BatchNorm-folded (weight, bias)."""

    def fold(self, weight: Tensor, bias: Tensor | None, bn, dim: int = 0, prepare=None, extra=()):
        """``fold_batch_norm(weight, bias, bn, dim)``, then ``prepare(weight, bias)`` if given
        (a re-layout done once instead of every call). The key does not hold ``prepare``
        (one cache serves one call site), only what ``extra`` adds to it."""

        def compute(weight, bias, *_):
            folded = fold_batch_norm(weight, bias, bn, dim)
            return prepare(*folded) if prepare is not None else folded

        stats = (bn.weight, bn.bias, bn.running_mean, bn.running_var)
        return self.get(compute, weight, bias, *stats, extra=(bn.eps, dim, *extra))


_ONEDNN_CONV = (
    torch.backends.mkldnn.is_available()
    and hasattr(torch.ops.mkldnn, "_convolution_pointwise")
    and hasattr(torch.ops.mkldnn, "_reorder_convolution_weight")
)


def packed_conv_applies(x: Tensor, *sources: Tensor | None) -> bool:
    """Whether ``conv_relu`` runs oneDNN's conv with a packed weight: a float32 CPU input in
    channels-last memory, outside autocast, on a torch built with oneDNN, with sources that
    can be cached (not inference tensors, which would need a re-pack every call)."""
    return (
        _ONEDNN_CONV
        and x.device.type == "cpu"
        and x.dtype == torch.float32
        and x.dim() == 4
        and x.is_contiguous(memory_format=torch.channels_last)
        and not torch.is_autocast_enabled("cpu")
        and not any(t is not None and t.is_inference() for t in sources)
    )


def pack_conv_weight(weight: Tensor, conv: nn.Conv2d, input_shape: tuple[int, ...]) -> Tensor:
    """``weight`` (O, C, k, k) float32 in oneDNN's own blocked layout for ``conv``'s geometry
    on inputs (C, H, W) = ``input_shape``, packed for batch 1 (oneDNN runs it at any batch)."""
    return torch.ops.mkldnn._reorder_convolution_weight(
        weight.contiguous(memory_format=torch.channels_last),
        list(conv.padding),
        list(conv.stride),
        list(conv.dilation),
        conv.groups,
        [1, *input_shape],
    )


def conv_relu(x: Tensor, conv: nn.Conv2d, weight: Tensor, bias: Tensor | None) -> Tensor:
    """relu(conv2d(x, weight, bias)) with ``conv``'s stride, padding, dilation and groups.
    ``weight`` is either a plain (O, C, k, k) tensor or one from ``pack_conv_weight``, which
    runs oneDNN's conv with the ReLU fused and without re-laying the weight out every call
    (the plain call does that re-layout: a batch-1 forward ran 0.5-0.7 ms faster packed,
    benchmarks/RESULTS.md item 24)."""
    if weight.layout == torch._mkldnn:
        return torch.ops.mkldnn._convolution_pointwise(
            x,
            weight,
            bias,
            list(conv.padding),
            list(conv.stride),
            list(conv.dilation),
            conv.groups,
            "relu",
            [],
            "",
        )
    out = F.conv2d(x, weight, bias, conv.stride, conv.padding, conv.dilation, conv.groups)
    return out.relu_()


class ConvBNReLU(nn.Sequential):
    """Conv2d (no bias) → BatchNorm2d → ReLU, with the children (and state-dict keys ``0.*``,
    ``1.*``) of the plain ``nn.Sequential``; at inference one conv with the BatchNorm folded in."""

    def __init__(self, cin: int, cout: int, k: int = 3, stride: int = 1, dilation: int = 1):
        pad = dilation * (k // 2)
        super().__init__(
            nn.Conv2d(cin, cout, k, stride=stride, padding=pad, dilation=dilation, bias=False),
            nn.BatchNorm2d(cout),
            nn.ReLU(inplace=True),
        )
        self._folded = FoldedWeights()
        self._folded_pointwise = FoldedWeights()  # the same, laid out as an (in, out) matrix

    def forward(self, x: Tensor) -> Tensor:
        if not use_fused_path(self):
            return super().forward(x)
        if self.is_pointwise and x.is_contiguous(memory_format=torch.channels_last):
            return self.pointwise([x])
        conv = self[0]
        if packed_conv_applies(x, conv.weight):
            shape = tuple(x.shape[1:])

            def pack(weight, bias):
                return pack_conv_weight(weight, conv, shape), bias

            weight, bias = self._folded.fold(
                conv.weight, conv.bias, self[1], prepare=pack, extra=("packed", shape)
            )
        else:
            weight, bias = self._folded.fold(conv.weight, conv.bias, self[1])
        return conv_relu(x, conv, weight, bias)

    @property
    def is_pointwise(self) -> bool:
        """A 1×1, stride-1, ungrouped conv: a matrix product per pixel."""
        conv = self[0]
        return conv.kernel_size == (1, 1) and conv.stride == (1, 1) and conv.groups == 1

    def pointwise(self, parts: list[Tensor]) -> Tensor:
        """The 1×1 block on the channel concatenation of ``parts`` without building it:
        Σ_i X_i·W_iᵀ over the pixels (W_i: the weight columns that read part i), then
        BatchNorm and ReLU. On channels-last memory the pixels are a (B·H·W, C) view, so this
        is one matrix product per part and no copy; in training the parts' gradients come back
        channels-last too (a concatenation's come back as strided slices, and the ReLU and
        BatchNorm backward of the branches ran several times slower on them). At inference the
        BatchNorm is folded in. parts: channels-last (B, C_i, H, W), Σ C_i = in_channels →
        (B, O, H, W) channels-last."""
        conv = self[0]
        fused = use_fused_path(self)
        if fused:
            weight, bias = self._folded_pointwise.fold(
                conv.weight, conv.bias, self[1], prepare=lambda w, b: (w.flatten(1).T, b)
            )  # (in, out), (out,)
        else:
            weight, bias = conv.weight.flatten(1).T, conv.bias
        B, _, H, W = parts[0].shape
        out = linear_of_concatenation([pixels(part) for part in parts], weight, bias)
        out = from_pixels(out, B, H, W)
        return out.relu_() if fused else self[2](self[1](out))


def pixels(x: Tensor) -> Tensor:
    """x (B, C, H, W) as its (B·H·W, C) matrix of pixels: a view for channels-last memory."""
    B, C, H, W = x.shape
    return x.permute(0, 2, 3, 1).reshape(B * H * W, C)


def from_pixels(rows: Tensor, B: int, H: int, W: int) -> Tensor:
    """(B·H·W, C) pixel rows → (B, C, H, W) with channels-last memory (a view)."""
    return rows.view(B, H, W, -1).permute(0, 3, 1, 2)


def linear_of_concatenation(parts: list[Tensor], weight: Tensor, bias: Tensor | None) -> Tensor:
    """[X_1 ‖ X_2 ‖ …]·W + b without building the concatenation: Σ_i X_i·W_i + b, W_i the rows
    of ``weight`` (in, out) that read part i, the later products accumulated in place.
    parts (N, C_i) with Σ C_i = in → (N, out). Follows autocast (the first product picks
    the dtype; the in-place ones, which autocast skips, are cast to it)."""
    out, start = None, 0
    for part in parts:
        rows = weight[start : start + part.shape[1]]
        if out is None:
            out = part @ rows if bias is None else torch.addmm(bias, part, rows)
        else:
            out = out.addmm_(part.to(out.dtype), rows.to(out.dtype))
        start += part.shape[1]
    return out


def deconv_bn_relu(
    x: Tensor, deconv: nn.ConvTranspose2d, bn: nn.BatchNorm2d, cache: FoldedWeights
) -> Tensor:
    """relu(bn(deconv(x))) for a 2×2, stride-2 ConvTranspose2d at inference: the
    non-overlapping deconvolution is one matrix product per input pixel plus a pixel shuffle,
    with the BatchNorm folded in. x (B, Cin, H, W) → (B, Cout, 2H, 2W), channels-last memory."""

    def prepare(weight: Tensor, bias: Tensor):  # (Cin, Cout, 2, 2), (Cout,)
        # out[b, o, 2i+di, 2j+dj] = Σ_c x[b, c, i, j]·W[c, o, di, dj] + bias[o]
        cin, cout = weight.shape[:2]
        kernel = weight.permute(0, 2, 3, 1).reshape(cin, 4 * cout)  # columns ordered (di, dj, o)
        return kernel, bias.repeat(4)

    kernel, bias = cache.fold(deconv.weight, deconv.bias, bn, dim=1, prepare=prepare)
    B, C, H, W = x.shape
    cout = kernel.shape[1] // 4
    out = torch.addmm(bias, pixels(x), kernel)  # (B·H·W, 4·Cout)
    out = out.view(B, H, W, 2, 2, cout).permute(0, 1, 3, 2, 4, 5).reshape(B, 2 * H, 2 * W, cout)
    return out.relu_().permute(0, 3, 1, 2)


def linear_bn_relu(x: Tensor, linear: nn.Linear, bn: nn.BatchNorm1d, cache: FoldedWeights):
    """relu(bn(linear(x))) at inference as one ``addmm`` with the BatchNorm folded in."""
    weight, bias = cache.fold(linear.weight, linear.bias, bn)
    return F.linear(x, weight, bias).relu_()


__all__ = [
    "ConvBNReLU",
    "conv_relu",
    "DerivedWeights",
    "FoldedWeights",
    "deconv_bn_relu",
    "fold_batch_norm",
    "from_pixels",
    "fused_inference",
    "linear_bn_relu",
    "linear_of_concatenation",
    "pack_conv_weight",
    "packed_conv_applies",
    "pixels",
    "use_fused_path",
]
