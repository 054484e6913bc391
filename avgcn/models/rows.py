"""Computing independent rows a chunk at a time, into outputs allocated once."""
from __future__ import annotations

from collections.abc import Callable, Sequence

import torch


def by_chunks(fn: Callable[..., torch.Tensor | tuple[torch.Tensor, ...]], sizes: Sequence[int],
              *inputs: torch.Tensor | None) -> torch.Tensor | tuple[torch.Tensor, ...]:
    """``fn`` on consecutive chunks (along dim 0, of ``sizes`` rows) of ``inputs`` (None: passed as
    None to every chunk), its outputs (a tensor or a tuple) joined along dim 0: ``torch.cat`` of
    the chunks' outputs, value for value.

    Without autograd each output is allocated once and filled chunk after chunk. Keeping every
    chunk's output until one ``cat`` leaves small long-lived blocks between each chunk's freed
    temporaries, and the C heap's resident memory grows chunk after chunk (the attention network
    on univ's 128-window batches: up to +57 MB; +10 MB filled in place; issue #26). With autograd:
    ``torch.cat`` (the training graph as before).
    """
    if len(sizes) <= 1:
        return fn(*inputs)
    chunks = zip(*((x.split(sizes) if x is not None else [None] * len(sizes)) for x in inputs))
    if torch.is_grad_enabled():
        parts = [fn(*c) for c in chunks]
        return torch.cat(parts) if isinstance(parts[0], torch.Tensor) else tuple(torch.cat(p) for p in zip(*parts))
    out: tuple[torch.Tensor, ...] = ()
    single, start = False, 0
    for c, size in zip(chunks, sizes):
        part = fn(*c)
        single = isinstance(part, torch.Tensor)
        parts = (part,) if single else part
        if not out:
            out = tuple(p.new_empty(sum(sizes), *p.shape[1:]) for p in parts)
        for o, p in zip(out, parts):
            o[start:start + size] = p
        start += size
        del part, parts  # freed before the next chunk's temporaries are made
    return out[0] if single else out


def split_sizes(rows: int, most: int) -> list[int]:
    """The sizes of ``torch.split(x, most)`` of ``rows`` rows: ``most`` each, the last the rest."""
    return [min(most, rows - s) for s in range(0, rows, most)]
