"""One place that turns a method name (or an encoder kind) into an encoder."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from functools import partial

from dcct.errors import DcctError
from dcct.methods import EncoderKind, MethodSpec, require_pixels
from dcct.models.base import Encoder
from dcct.models.cnn import FermCNNEncoder, SveaCNNEncoder
from dcct.models.config import EncoderConfig
from dcct.models.lite_vit import CNNOnlyEncoder, LiteViTEncoder
from dcct.models.patch_vit import PatchViTEncoder
from dcct.models.svea_vit import SveaViTEncoder
from dcct.views import check_views

_Builder = Callable[[tuple[str, ...], int, EncoderConfig], Encoder]

ENCODER_BUILDERS: dict[str, _Builder] = {
    "lite_vit": LiteViTEncoder,
    "patch_vit16": partial(PatchViTEncoder, patch_size=16),
    "patch_vit8": partial(PatchViTEncoder, patch_size=8),
    "cnn_only": CNNOnlyEncoder,
    "ferm_cnn": FermCNNEncoder,
    "svea_cnn": SveaCNNEncoder,
    "svea_vit": SveaViTEncoder,
}


def make_encoder_of_kind(
    kind: EncoderKind | str,
    views: Sequence[str],
    image_size: int,
    config: EncoderConfig | None = None,
) -> Encoder:
    """Build an encoder by kind (see `ENCODER_BUILDERS`) for square images of side `image_size`."""
    try:
        builder = ENCODER_BUILDERS[kind]
    except KeyError:
        raise DcctError(f"unknown encoder kind {kind!r}; choose from " + ", ".join(ENCODER_BUILDERS)) from None
    if not isinstance(image_size, int) or isinstance(image_size, bool) or image_size < 1:
        raise DcctError(f"image_size must be a positive integer (the crop size), got {image_size!r}")
    return builder(check_views(views), image_size, config if config is not None else EncoderConfig())


def make_encoder(
    method: MethodSpec,
    image_size: int,
    config: EncoderConfig | None = None,
    views: Sequence[str] | None = None,
) -> Encoder:
    """Build the encoder of `method` (a pixel method of `dcct.methods.METHODS`).

    `image_size` is the side the encoder sees, i.e. after the crop. `views` defaults to the
    method's views; `config` defaults to the `paper` preset.
    """
    spec = require_pixels(method, "make_encoder")
    return make_encoder_of_kind(spec.encoder, spec.views if views is None else views, image_size, config)
