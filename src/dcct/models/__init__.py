"""Image encoders: the lite ViT (dcct), its ablations and the FERM/SVEA baselines, behind one factory."""

from dcct.data.pixels import to_unit_float
from dcct.models.base import Encoder
from dcct.models.config import (
    CPU,
    ENCODER_PRESETS,
    PAPER,
    EncoderConfig,
    SveaViTConfig,
    TransformerConfig,
)
from dcct.models.factory import ENCODER_BUILDERS, make_encoder, make_encoder_of_kind

__all__ = [
    "CPU",
    "ENCODER_BUILDERS",
    "ENCODER_PRESETS",
    "PAPER",
    "Encoder",
    "EncoderConfig",
    "SveaViTConfig",
    "TransformerConfig",
    "make_encoder",
    "make_encoder_of_kind",
    "to_unit_float",
]
