"""A standard pre-norm Transformer encoder (ViT / timm style), shared by every ViT in dcct.

Layer: x + MHSA(LN(x)), then x + MLP(LN(x)) with GELU. We do not copy CCT's own layer, which
renormalises the residual stream after attention (its maintainers call that a bad merge, CCT issue
#25). No dropout and no stochastic depth: CCT's classification code passes dropout 0.1 (and
stochastic depth 0.1), but an RL update runs every network in train mode, so dropout would add
noise to each Q target and each policy step, where FERM's and SVEA's encoders have none.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from dcct.models.base import TokenStream
from dcct.models.config import TransformerConfig


class MultiHeadSelfAttention(nn.Module):
    """Multi-head self-attention on (B, N, D) through `F.scaled_dot_product_attention`."""

    def __init__(self, dim: int, num_heads: int, qkv_bias: bool = False) -> None:
        super().__init__()
        self.num_heads = num_heads
        self.qkv = nn.Linear(dim, 3 * dim, bias=qkv_bias)  # no qkv bias, as CCT and svea-vit
        self.proj = nn.Linear(dim, dim)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        b, n, d = x.shape
        q, k, v = self.qkv(x).reshape(b, n, 3, self.num_heads, d // self.num_heads).permute(2, 0, 3, 1, 4)
        if q.device.type == "cpu" and q.dtype == torch.bfloat16:
            # Under bf16 autocast on CPU, PyTorch's bf16 attention backward is several times slower than
            # fp32's (docs/performance.md); attention is a small share of the FLOPs.
            x = F.scaled_dot_product_attention(q.float(), k.float(), v.float()).to(q.dtype)
        else:
            x = F.scaled_dot_product_attention(q, k, v)
        return self.proj(x.transpose(1, 2).reshape(b, n, d))


class TransformerLayer(nn.Module):
    """Pre-norm Transformer encoder layer: LN -> MHSA -> residual; LN -> GELU MLP -> residual."""

    def __init__(self, dim: int, num_heads: int, mlp_ratio: float = 1.0) -> None:
        super().__init__()
        hidden = max(1, int(dim * mlp_ratio))
        self.norm1 = nn.LayerNorm(dim)
        self.attn = MultiHeadSelfAttention(dim, num_heads)
        self.norm2 = nn.LayerNorm(dim)
        self.mlp = nn.Sequential(nn.Linear(dim, hidden), nn.GELU(), nn.Linear(hidden, dim))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = x + self.attn(self.norm1(x))
        return x + self.mlp(self.norm2(x))


class TransformerEncoder(nn.Module):
    """`depth` pre-norm layers followed by the final LayerNorm that pre-norm stacks need."""

    def __init__(self, dim: int, depth: int, num_heads: int, mlp_ratio: float = 1.0) -> None:
        super().__init__()
        self.layers = nn.Sequential(*[TransformerLayer(dim, num_heads, mlp_ratio) for _ in range(depth)])
        self.norm = nn.LayerNorm(dim)
        self.apply(init_transformer_weights)

    @classmethod
    def from_config(cls, config: TransformerConfig) -> TransformerEncoder:
        return cls(config.embed_dim, config.depth, config.num_heads, config.mlp_ratio)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.norm(self.layers(x))


def init_transformer_weights(m: nn.Module) -> None:
    """ViT/CCT init: Linear weights truncated-normal (std 0.02), zero biases; LayerNorm to identity."""
    if isinstance(m, nn.Linear):
        nn.init.trunc_normal_(m.weight, std=0.02)
        if m.bias is not None:
            nn.init.zeros_(m.bias)
    elif isinstance(m, nn.LayerNorm):
        nn.init.ones_(m.weight)
        nn.init.zeros_(m.bias)


class TokenTransformerStream(TokenStream):
    """One view's stream of every per-view ViT in dcct: tokens, then the Transformer;
    (B, C, H, W) -> (B, N, embed_dim).

    tokenizer: (B, C, H, W) -> (B, N, embed_dim), with `num_tokens` and `token_dim` attributes: the
        lite ViT's conv tokenizer, or the patching ablation's linear patch embedding.
    """

    def __init__(self, tokenizer: TokenStream, transformer: TransformerEncoder) -> None:
        super().__init__()
        self.tokenizer = tokenizer
        self.transformer = transformer
        self.num_tokens = tokenizer.num_tokens
        self.token_dim = tokenizer.token_dim
        # torch leaves the hook registration unannotated.
        self._register_load_state_dict_pre_hook(_rename_patch_embedding)  # type: ignore[no-untyped-call]

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.transformer(self.tokenizer(x))


def _rename_patch_embedding(state_dict: dict[str, torch.Tensor], prefix: str, *args: object) -> None:
    """Load a state dict that names the patch ViT's tokenizer `embedding`, as checkpoints of an
    earlier layout do."""
    old = prefix + "embedding."
    for key in [k for k in state_dict if k.startswith(old)]:
        state_dict[prefix + "tokenizer." + key[len(old) :]] = state_dict.pop(key)
