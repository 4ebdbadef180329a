"""Encoder hyperparameters, with two named presets: `paper` (faithful) and `cpu` (cheap).

One config serves every encoder kind; each kind reads the fields it needs (the lite ViT reads
`transformer` and the tokenizer fields, the patch ViTs read the same `transformer` so that the patching
ablation changes only the tokenizer, SVEA's ViT reads `svea_vit`, the CNNs read `cnn_filters` and their
layer counts).
See docs/learning_core.md ("Encoders") for the measured cost of each choice.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import ClassVar, Literal

from dcct.errors import DcctError
from dcct.limits import check_sizes
from dcct.registry import PRESETS

Fusion = Literal["flatten", "mean"]
FUSIONS: tuple[str, ...] = ("flatten", "mean")


def _require_positive(section: str, values: dict[str, object]) -> None:
    for name, value in values.items():
        if not isinstance(value, int) or isinstance(value, bool) or value < 1:
            raise DcctError(f"{section}.{name} must be a positive integer, got {value!r}; set it to 1 or more")


@dataclass(frozen=True)
class TransformerConfig:
    """The shape of one Transformer encoder (a stack of pre-norm layers). Frozen."""

    SECTION: ClassVar[str] = "encoder.transformer"
    embed_dim: int = 128
    """Token dimension (CCT-2: 128)."""
    depth: int = 2
    """Transformer layers (CCT-2: 2)."""
    num_heads: int = 2
    """Attention heads per layer (CCT-2: 2); must divide `embed_dim`."""
    mlp_ratio: float = 1.0
    """Hidden width of each layer's MLP as a multiple of `embed_dim` (CCT-2: 1)."""

    def __post_init__(self) -> None:
        section = self.SECTION
        _require_positive(section, {"embed_dim": self.embed_dim, "depth": self.depth, "num_heads": self.num_heads})
        check_sizes(section, {"embed_dim": self.embed_dim, "depth": self.depth, "num_heads": self.num_heads})
        if not self.mlp_ratio > 0:
            raise DcctError(f"{section}.mlp_ratio must be > 0, got {self.mlp_ratio!r}; use e.g. 1.0")
        if self.embed_dim % self.num_heads:
            raise DcctError(
                f"{section}.embed_dim {self.embed_dim} is not divisible by {section}.num_heads {self.num_heads}; "
                "pick a head count that divides it"
            )


@dataclass(frozen=True)
class SveaViTConfig(TransformerConfig):
    """SVEA's ViT baseline (its SharedTransformer): patches, a class token, positions, and this shape."""

    SECTION: ClassVar[str] = "encoder.svea_vit"
    embed_dim: int = 128
    """Token dimension (svea-vit: 128)."""
    depth: int = 4
    """Transformer layers (svea-vit: 4)."""
    num_heads: int = 8
    """Attention heads per layer (svea-vit: 8); must divide `embed_dim`."""
    mlp_ratio: float = 1.0
    """Hidden width of each layer's MLP as a multiple of `embed_dim` (svea-vit: 1)."""
    patch_size: int = 8
    """Side of each square patch in pixels (svea-vit: 8)."""

    def __post_init__(self) -> None:
        super().__post_init__()
        _require_positive(self.SECTION, {"patch_size": self.patch_size})
        check_sizes(self.SECTION, {"patch_size": self.patch_size})


@dataclass(frozen=True)
class EncoderConfig:
    """Hyperparameters of the image encoders. Frozen: derive variants with `dataclasses.replace`."""

    feature_dim: int = 50
    """Size of the feature vector every encoder outputs (FERM/CURL use 50)."""

    # Lite ViT (CCT without positional embedding and SeqPool), also the patch ViT ablations.
    transformer: TransformerConfig = field(default_factory=TransformerConfig)
    """Each view stream's Transformer, for the lite ViT and the patch ViT ablations."""
    tokenizer_layers: int = 2
    """Conv blocks [conv3x3 -> ReLU -> MaxPool(3, 2, 1)] in the conv tokenizer (CCT 3x2: 2)."""
    tokenizer_filters: int | None = None
    """Filters of every tokenizer conv but the last (which always has `transformer.embed_dim`).
    None means `transformer.embed_dim`, as the paper states; CCT's own code uses 64."""
    first_conv_stride: int = 1
    """Stride of the first tokenizer conv. 1 is faithful (84 px -> 441 tokens); 2 is the cheaper
    option in the spirit of CCT's 7x2 tokenizer (84 px -> 121 tokens)."""
    fusion: Fusion = "flatten"
    """How each stream's tokens reach the fusion Linear: 'flatten' (the paper's late fusion: flatten,
    concatenate streams, Linear, LayerNorm) or 'mean' (mean-pool tokens per stream first)."""

    svea_vit: SveaViTConfig = field(default_factory=SveaViTConfig)
    """SVEA's ViT baseline (svea-vit)."""

    # CNN baselines.
    cnn_filters: int = 32
    """Filters of every conv in FERM's and SVEA's CNNs (both: 32)."""
    ferm_cnn_layers: int = 4
    """Conv layers of FERM's CNN (FERM: 4, the first with stride 2)."""
    svea_cnn_layers: int = 11
    """Conv layers of SVEA's CNN (SVEA: 11, the first with stride 2)."""

    def __post_init__(self) -> None:
        positive: dict[str, object] = {
            "feature_dim": self.feature_dim,
            "tokenizer_layers": self.tokenizer_layers,
            "cnn_filters": self.cnn_filters,
            "ferm_cnn_layers": self.ferm_cnn_layers,
            "svea_cnn_layers": self.svea_cnn_layers,
        }
        if self.tokenizer_filters is not None:
            positive["tokenizer_filters"] = self.tokenizer_filters
        _require_positive("encoder", positive)
        check_sizes("encoder", positive)
        if self.first_conv_stride not in (1, 2):
            raise DcctError(f"encoder first_conv_stride must be 1 or 2, got {self.first_conv_stride!r}")
        if self.fusion not in FUSIONS:
            raise DcctError(f"unknown encoder fusion {self.fusion!r}; choose from " + ", ".join(FUSIONS))

    @property
    def tokenizer_hidden_filters(self) -> int:
        """Filters of the tokenizer convs before the last one (resolves None to `transformer.embed_dim`)."""
        return self.transformer.embed_dim if self.tokenizer_filters is None else self.tokenizer_filters


#: Faithful to the paper and CCT: CCT-2-like streams (dim 128, 2 layers, 2 heads, MLP ratio 1)
#: on CCT's 3x2 tokenizer with filters = embed dim, stride 1 (84 px -> 21x21 = 441 tokens per view),
#: flatten late fusion to 50 features. GPU work (its cost on a CPU: docs/performance.md).
PAPER = EncoderConfig()

#: Cheap but still the method (conv tokenizer, no positional embedding, per-view streams, flatten
#: late fusion), sized for a 2-core CPU at 56 px crops: dim 64, one layer, 2 heads, a stride-2 first
#: conv (as CCT's 7x2 tokenizer) with 32 filters -> 7x7 = 49 tokens per view. This is the shape that
#: learned Reach on CPU in the second CPU probe (docs/decisions.md); docs/learning_core.md has the measured costs
#: (and a cheaper dim-32 shape). The baselines keep their published sizes in both presets.
CPU = dataclasses.replace(
    PAPER,
    transformer=TransformerConfig(embed_dim=64, depth=1, num_heads=2),
    tokenizer_filters=32,
    first_conv_stride=2,
)

ENCODER_PRESETS: dict[str, EncoderConfig] = {"paper": PAPER, "cpu": CPU}
assert tuple(ENCODER_PRESETS) == PRESETS, "an encoder preset for every training preset"
