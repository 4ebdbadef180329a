"""The CCT convolutional tokenizer (paper eq. 2): image -> sequence of tokens, no positional embedding.

Each block is Conv3x3 (pad 1, no bias) -> ReLU -> MaxPool(3, stride 2, pad 1), computed as
Conv -> MaxPool -> ReLU, which is the same function and cheaper (see below). With two blocks at
stride 1 an 84x84 image becomes a 21x21 grid, i.e. 441 tokens of `embed_dim` channels. The
overlapping convs carry position, which is why the lite ViT needs no positional embedding.
"""

from __future__ import annotations

import torch
from torch import nn

from dcct.errors import DcctError
from dcct.models.base import TokenStream


def _halved(size: int) -> int:
    """Output size of a 3x3 window with stride 2 and padding 1 (conv or max pool): ceil(size / 2)."""
    return (size + 2 - 3) // 2 + 1


def conv_tokenizer_grid(image_size: int, num_layers: int, first_conv_stride: int) -> int:
    """Side of the token grid the tokenizer produces from a square image."""
    size = image_size
    for i in range(num_layers):
        if i == 0 and first_conv_stride == 2:
            size = _halved(size)
        size = _halved(size)
    return size


class ConvTokenizer(TokenStream):
    """CCT's conv tokenizer for one view: (B, C, H, W) float -> (B, N, embed_dim) tokens.

    Every conv but the last has `hidden_filters` filters; the last has `embed_dim`. The paper sets
    all filters to the embedding dimension (hidden_filters = embed_dim).
    """

    def __init__(
        self,
        in_channels: int,
        image_size: int,
        embed_dim: int,
        num_layers: int = 2,
        hidden_filters: int | None = None,
        first_conv_stride: int = 1,
    ) -> None:
        super().__init__()
        grid = conv_tokenizer_grid(image_size, num_layers, first_conv_stride)
        if image_size < 1 or grid < 2:
            raise DcctError(
                f"image size {image_size} is too small for a {num_layers}-block conv tokenizer "
                f"(first stride {first_conv_stride}) - it leaves a {grid}x{grid} token grid; "
                "use larger images or fewer tokenizer_layers"
            )
        hidden = embed_dim if hidden_filters is None else hidden_filters
        filters = [in_channels] + [hidden] * (num_layers - 1) + [embed_dim]
        blocks = []
        for i in range(num_layers):
            stride = first_conv_stride if i == 0 else 1
            # Pool, then ReLU: the same function and gradients as eq. 2's Conv -> ReLU -> MaxPool
            # (ReLU is monotone, so it commutes with max), but ReLU and its backward touch a quarter
            # of the values (docs/performance.md measures it). Parameter names are unchanged.
            blocks += [
                nn.Conv2d(filters[i], filters[i + 1], kernel_size=3, stride=stride, padding=1, bias=False),
                nn.MaxPool2d(kernel_size=3, stride=2, padding=1),
                nn.ReLU(inplace=True),
            ]
        self.convs = nn.Sequential(*blocks)
        self.grid_size = grid
        self.num_tokens = grid * grid
        self.token_dim = embed_dim
        for m in self.modules():
            if isinstance(m, nn.Conv2d):
                nn.init.kaiming_normal_(m.weight)  # as CCT's tokenizer

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        # channels_last end to end: faster convs and max-pools, and the tokens come out contiguous.
        x = x.contiguous(memory_format=torch.channels_last)
        return self.convs(x).flatten(2).transpose(1, 2)
