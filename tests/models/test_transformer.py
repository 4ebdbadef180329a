"""The Transformer building blocks against torch's reference attention, and the tokenizer arithmetic."""

from __future__ import annotations

import pytest
import torch
from torch import nn

from dcct.models.tokenizer import ConvTokenizer, conv_tokenizer_grid
from dcct.models.transformer import MultiHeadSelfAttention, TransformerEncoder, TransformerLayer


@pytest.mark.parametrize("heads", [1, 2, 4])
def test_attention_matches_torch_multihead_attention(heads):
    torch.manual_seed(0)
    dim = 16
    ours = MultiHeadSelfAttention(dim, heads)
    ref = nn.MultiheadAttention(dim, heads, bias=True, batch_first=True)
    with torch.no_grad():
        ref.in_proj_weight.copy_(ours.qkv.weight)
        ref.in_proj_bias.zero_()  # ours has no qkv bias
        ref.out_proj.weight.copy_(ours.proj.weight)
        ref.out_proj.bias.copy_(ours.proj.bias.normal_())
    x = torch.randn(3, 7, dim)
    expected, _ = ref(x, x, x, need_weights=False)
    torch.testing.assert_close(ours(x), expected, rtol=1e-4, atol=1e-5)


def test_layer_is_pre_norm_with_residuals():
    torch.manual_seed(0)
    layer = TransformerLayer(8, 2, mlp_ratio=2.0)
    x = torch.randn(2, 5, 8)
    h = x + layer.attn(layer.norm1(x))
    expected = h + layer.mlp(layer.norm2(h))
    torch.testing.assert_close(layer(x), expected)
    assert layer.mlp[0].out_features == 16 and isinstance(layer.mlp[1], nn.GELU)


def test_encoder_ends_with_layer_norm_and_has_no_dropout():
    encoder = TransformerEncoder(8, depth=3, num_heads=2)
    assert len(encoder.layers) == 3 and isinstance(encoder.norm, nn.LayerNorm)
    assert not any(isinstance(m, nn.Dropout) for m in encoder.modules())
    x = torch.randn(2, 5, 8)
    encoder.train()
    torch.testing.assert_close(encoder(x), encoder(x))  # train mode is deterministic


def test_encoder_is_permutation_equivariant_without_positions():
    # Without a positional embedding the Transformer cannot tell token order; position must come from the convs.
    torch.manual_seed(0)
    encoder = TransformerEncoder(8, depth=2, num_heads=2)
    x = torch.randn(2, 6, 8)
    perm = torch.randperm(6)
    torch.testing.assert_close(encoder(x)[:, perm], encoder(x[:, perm]), rtol=1e-4, atol=1e-5)


@pytest.mark.parametrize(
    ("size", "layers", "stride", "grid"), [(84, 2, 1, 21), (84, 2, 2, 11), (56, 2, 2, 7), (32, 1, 1, 16), (33, 2, 1, 9)]
)
def test_tokenizer_grid_matches_the_real_output(size, layers, stride, grid):
    assert conv_tokenizer_grid(size, layers, stride) == grid
    tokenizer = ConvTokenizer(1, size, 4, num_layers=layers, hidden_filters=2, first_conv_stride=stride)
    assert tokenizer(torch.rand(2, 1, size, size)).shape == (2, grid * grid, 4)


def test_tokenizer_hidden_filters_apply_to_all_but_the_last_conv():
    tokenizer = ConvTokenizer(3, 32, 16, num_layers=3, hidden_filters=5)
    convs = [m for m in tokenizer.modules() if isinstance(m, nn.Conv2d)]
    assert [(c.in_channels, c.out_channels) for c in convs] == [(3, 5), (5, 5), (5, 16)]
