"""Every encoder kind: shapes, view handling, weight separation, input types, copies, errors."""

from __future__ import annotations

import copy
import dataclasses
import itertools

import pytest
import torch
from torch import nn

from dcct.errors import DcctError
from dcct.methods import METHODS, get_method
from dcct.models import (
    CPU,
    PAPER,
    Encoder,
    EncoderConfig,
    SveaViTConfig,
    TransformerConfig,
    make_encoder,
    make_encoder_of_kind,
)
from dcct.models.cnn import FermCNNEncoder, SveaCNNEncoder
from dcct.models.fusion import LateFusionEncoder
from dcct.models.lite_vit import CNNOnlyEncoder, LiteViTEncoder
from dcct.models.patch_vit import PatchViTEncoder
from dcct.models.svea_vit import SveaViTEncoder
from dcct.models.tokenizer import ConvTokenizer
from dcct.views import ALL_VIEWS, VIEW_CHANNELS, check_views

SIZE = 48  # the smallest handy size every kind accepts (SVEA's 11-layer CNN needs >= 43 px)
TINY = EncoderConfig(
    feature_dim=8,
    transformer=TransformerConfig(embed_dim=8, depth=1, num_heads=2),
    tokenizer_filters=4,
    svea_vit=SveaViTConfig(embed_dim=8, depth=1, num_heads=2),
    cnn_filters=4,
)
KINDS = ("lite_vit", "patch_vit16", "patch_vit8", "cnn_only", "ferm_cnn", "svea_cnn", "svea_vit")
LATE_FUSION_KINDS = ("lite_vit", "patch_vit16", "patch_vit8", "cnn_only")
VIEW_SETS = [
    combo
    for r in range(1, len(ALL_VIEWS) + 1)
    for combo in itertools.combinations(ALL_VIEWS, r)
    if "saliency" not in combo or "eye_to_hand" in combo
]


def random_obs(views, batch=3, size=SIZE, seed=0) -> dict[str, torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    return {
        v: torch.randint(0, 256, (batch, VIEW_CHANNELS[v], size, size), dtype=torch.uint8, generator=g) for v in views
    }


def build(kind, views=ALL_VIEWS, config=TINY, size=SIZE, seed=0) -> Encoder:
    torch.manual_seed(seed)
    return make_encoder_of_kind(kind, views, size, config)


def test_view_sets_cover_every_valid_combination():
    assert len(VIEW_SETS) == 5
    for views in VIEW_SETS:
        check_views(views)


@pytest.mark.parametrize("views", VIEW_SETS, ids="+".join)
@pytest.mark.parametrize("kind", KINDS)
def test_output_shape_for_every_kind_and_view_set(kind, views):
    encoder = build(kind, views)
    out = encoder(random_obs(views, batch=3))
    assert out.shape == (3, TINY.feature_dim)
    assert encoder.feature_dim == TINY.feature_dim
    assert encoder.views == check_views(views)
    assert torch.isfinite(out).all()


@pytest.mark.parametrize("method", list(METHODS))
def test_make_encoder_follows_the_method_registry(method):
    expected_class = {
        "lite_vit": LiteViTEncoder,
        "patch_vit16": PatchViTEncoder,
        "patch_vit8": PatchViTEncoder,
        "cnn_only": CNNOnlyEncoder,
        "ferm_cnn": FermCNNEncoder,
        "svea_cnn": SveaCNNEncoder,
        "svea_vit": SveaViTEncoder,
    }
    spec = METHODS[method]
    encoder = make_encoder(spec, SIZE, TINY)
    assert type(encoder) is expected_class[spec.encoder]
    assert encoder.views == spec.views
    assert encoder(random_obs(spec.views)).shape == (3, TINY.feature_dim)
    if spec.encoder.startswith("patch_vit"):
        assert encoder.patch_size == int(spec.encoder.removeprefix("patch_vit"))


def test_make_encoder_accepts_other_views():
    encoder = make_encoder(METHODS["dcct"], SIZE, TINY, views=["eye_to_hand", "eye_in_hand"])
    assert encoder.views == ("eye_in_hand", "eye_to_hand")


@pytest.mark.parametrize("kind", KINDS)
def test_rows_of_a_batch_are_encoded_independently(kind):
    encoder = build(kind)
    obs = random_obs(ALL_VIEWS, batch=4)
    full = encoder(obs)
    first = encoder({v: x[:1] for v, x in obs.items()})
    torch.testing.assert_close(full[:1], first, rtol=1e-4, atol=1e-5)


@pytest.mark.parametrize("kind", KINDS)
def test_uint8_and_unit_float_inputs_give_the_same_features(kind):
    encoder = build(kind)
    obs = random_obs(ALL_VIEWS)
    as_float = {v: x.float() / 255.0 for v, x in obs.items()}
    torch.testing.assert_close(encoder(obs), encoder(as_float), rtol=1e-5, atol=1e-5)


@pytest.mark.parametrize("kind", KINDS)
def test_every_view_changes_the_features(kind):
    encoder = build(kind)
    obs = random_obs(ALL_VIEWS)
    base = encoder(obs)
    for view in ALL_VIEWS:
        changed = dict(obs, **{view: 255 - obs[view]})
        assert not torch.allclose(encoder(changed), base), f"{kind} ignores the {view} view"


@pytest.mark.parametrize("kind", LATE_FUSION_KINDS)
def test_views_have_separate_weights(kind):
    encoder = build(kind)
    assert isinstance(encoder, LateFusionEncoder)
    param_ids = {v: {id(p) for p in s.parameters()} for v, s in encoder.streams.items()}
    for a, b in itertools.combinations(ALL_VIEWS, 2):
        assert not param_ids[a] & param_ids[b], f"{a} and {b} share parameters"

    obs = random_obs(ALL_VIEWS)
    tokens = encoder.stream_tokens(obs)
    tokens["eye_in_hand"].sum().backward()
    for view, stream in encoder.streams.items():
        grads = [p.grad for p in stream.parameters()]
        if view == "eye_in_hand":
            assert all(g is not None and g.abs().sum() > 0 for g in grads)
        else:
            assert all(g is None for g in grads), f"eye_in_hand's tokens depend on the {view} stream"

    # Changing one view's image leaves the other streams' tokens untouched.
    changed = encoder.stream_tokens(dict(obs, eye_to_hand=255 - obs["eye_to_hand"]))
    torch.testing.assert_close(changed["eye_in_hand"], tokens["eye_in_hand"].detach())
    torch.testing.assert_close(changed["saliency"], tokens["saliency"].detach())
    assert not torch.allclose(changed["eye_to_hand"], tokens["eye_to_hand"])


def test_paper_tokenizer_gives_441_tokens_at_84_px():
    encoder = make_encoder(METHODS["dcct"], 84, PAPER)
    for stream in encoder.streams.values():
        assert stream.num_tokens == 441
        assert stream.tokenizer.grid_size == 21
    tokens = encoder.stream_tokens(random_obs(ALL_VIEWS, batch=1, size=84))
    assert {tuple(t.shape) for t in tokens.values()} == {(1, 441, 128)}
    assert encoder.fusion.linear.in_features == 3 * 441 * 128


def test_paper_tokenizer_matches_cct_3x2():
    tokenizer = make_encoder(METHODS["dcct"], 84, PAPER).streams["eye_in_hand"].tokenizer
    convs = [m for m in tokenizer.modules() if isinstance(m, nn.Conv2d)]
    pools = [m for m in tokenizer.modules() if isinstance(m, nn.MaxPool2d)]
    assert [(c.in_channels, c.out_channels) for c in convs] == [(3, 128), (128, 128)]
    assert all(c.kernel_size == (3, 3) and c.stride == (1, 1) and c.padding == (1, 1) and c.bias is None for c in convs)
    assert all((p.kernel_size, p.stride, p.padding) == (3, 2, 1) for p in pools) and len(pools) == 2


@pytest.mark.parametrize(
    ("size", "stride", "tokens"), [(84, 1, 441), (84, 2, 121), (56, 1, 196), (56, 2, 49), (64, 2, 64)]
)
def test_token_count_follows_size_and_first_stride(size, stride, tokens):
    config = dataclasses.replace(TINY, first_conv_stride=stride)
    encoder = build("lite_vit", ["eye_to_hand"], config, size)
    assert encoder.streams["eye_to_hand"].num_tokens == tokens
    assert encoder.stream_tokens(random_obs(["eye_to_hand"], 1, size))["eye_to_hand"].shape[1] == tokens


def test_cpu_preset_gives_49_tokens_at_56_px():
    encoder = make_encoder(METHODS["dcct"], 56, CPU)
    assert all(s.num_tokens == 49 for s in encoder.streams.values())
    assert encoder(random_obs(ALL_VIEWS, 2, 56)).shape == (2, 50)


def _free_parameters(module: nn.Module) -> list[str]:
    """Parameters not owned by a Conv2d, Linear or LayerNorm (e.g. positional embeddings, CLS tokens)."""
    return [
        f"{name}.{p}" if name else p
        for name, m in module.named_modules()
        if not isinstance(m, (nn.Conv2d, nn.Linear, nn.LayerNorm))
        for p, _ in m.named_parameters(recurse=False)
    ]


@pytest.mark.parametrize("kind", ["lite_vit", "cnn_only"])
def test_conv_tokenizer_encoders_have_no_positional_embedding(kind):
    assert _free_parameters(build(kind)) == []


@pytest.mark.parametrize(("kind", "patch"), [("patch_vit16", 16), ("patch_vit8", 8)])
def test_patch_vits_have_a_learnable_positional_embedding_per_view(kind, patch):
    encoder = build(kind)
    assert sorted(_free_parameters(encoder)) == sorted(f"streams.{v}.tokenizer.pos_embed" for v in ALL_VIEWS)
    tokens = (SIZE // patch) ** 2
    for stream in encoder.streams.values():
        assert stream.tokenizer.pos_embed.shape == (1, tokens, TINY.transformer.embed_dim)
        assert stream.num_tokens == tokens
    encoder(random_obs(ALL_VIEWS)).sum().backward()
    assert all(s.tokenizer.pos_embed.grad.abs().sum() > 0 for s in encoder.streams.values())


def test_svea_vit_has_cls_token_and_positions_for_every_patch():
    encoder = build("svea_vit", ["eye_in_hand", "eye_to_hand"])
    assert sorted(_free_parameters(encoder)) == ["cls_token", "pos_embed"]
    assert encoder.pos_embed.shape == (1, (SIZE // 8) ** 2 + 1, TINY.svea_vit.embed_dim)
    assert encoder.patch_embed.in_channels == 6  # views stacked as channels
    out = encoder(random_obs(encoder.views))
    assert out.abs().max() < 1  # Tanh head


def test_cnn_only_is_the_lite_vit_without_its_transformer():
    lite, cnn = build("lite_vit"), build("cnn_only")
    lite_tokenizer = {k.replace(".tokenizer", ""): p.shape for k, p in lite.named_parameters() if ".tokenizer." in k}
    cnn_tokenizer = {k: p.shape for k, p in cnn.named_parameters() if k.startswith("streams.")}
    assert lite_tokenizer == cnn_tokenizer
    assert not any(isinstance(m, nn.Linear) for m in cnn.streams.modules())
    assert lite.fusion.linear.in_features == cnn.fusion.linear.in_features


@pytest.mark.parametrize("kind", LATE_FUSION_KINDS)
def test_fusion_modes_differ_in_the_width_of_the_fusion_linear(kind):
    flat = build(kind)
    mean = build(kind, config=dataclasses.replace(TINY, fusion="mean"))
    shapes = [(s.num_tokens, s.token_dim) for s in flat.streams.values()]
    assert flat.fusion.linear.in_features == sum(n * d for n, d in shapes)
    assert mean.fusion.linear.in_features == sum(d for _, d in shapes)
    assert mean(random_obs(ALL_VIEWS)).shape == (3, TINY.feature_dim)


def test_ferm_cnn_matches_ferm_at_84_px():
    encoder = make_encoder(METHODS["ferm"], 84, PAPER)
    convs = [m for m in encoder.modules() if isinstance(m, nn.Conv2d)]
    assert [c.stride for c in convs] == [(2, 2), (1, 1), (1, 1), (1, 1)]
    assert convs[0].in_channels == 6 and all(c.out_channels == 32 for c in convs)
    assert encoder.head[0].in_features == 32 * 35 * 35 and encoder.head[0].out_features == 50
    assert isinstance(encoder.head[-1], nn.LayerNorm)
    assert make_encoder(METHODS["ferm"], 84, PAPER, views=ALL_VIEWS).convs[0].in_channels == 7  # + saliency channel


def test_svea_cnn_matches_svea_at_84_px():
    encoder = make_encoder(METHODS["svea-cnn"], 84, PAPER)
    convs = [m for m in encoder.modules() if isinstance(m, nn.Conv2d)]
    assert len(convs) == 11 and convs[0].stride == (2, 2) and all(c.stride == (1, 1) for c in convs[1:])
    assert encoder.head[0].in_features == 32 * 21 * 21
    assert isinstance(encoder.head[1], nn.LayerNorm) and isinstance(encoder.head[2], nn.Tanh)


@pytest.mark.parametrize("kind", KINDS)
def test_encoders_deepcopy_into_independent_modules(kind):
    encoder = build(kind)
    obs = random_obs(ALL_VIEWS)
    twin = copy.deepcopy(encoder)
    torch.testing.assert_close(twin(obs), encoder(obs))
    assert not {id(p) for p in twin.parameters()} & {id(p) for p in encoder.parameters()}
    before = encoder(obs).detach().clone()
    with torch.no_grad():
        for p in twin.parameters():
            p.add_(0.1)
    torch.testing.assert_close(encoder(obs), before)
    assert not torch.allclose(twin(obs), before)


def test_presets():
    assert PAPER.transformer == TransformerConfig(embed_dim=128, depth=2, num_heads=2, mlp_ratio=1.0)
    assert (PAPER.tokenizer_layers, PAPER.tokenizer_hidden_filters, PAPER.first_conv_stride) == (2, 128, 1)
    assert (PAPER.fusion, PAPER.feature_dim) == ("flatten", 50)
    assert PAPER.svea_vit == SveaViTConfig(patch_size=8, embed_dim=128, depth=4, num_heads=8, mlp_ratio=1.0)
    assert CPU.fusion == "flatten" and CPU.first_conv_stride == 2
    assert CPU.transformer.embed_dim < PAPER.transformer.embed_dim and CPU.svea_vit == PAPER.svea_vit


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"transformer": {"embed_dim": 30, "num_heads": 4}}, "transformer.embed_dim 30 is not divisible by"),
        ({"svea_vit": {"embed_dim": 100, "num_heads": 8}}, "svea_vit.embed_dim 100 is not divisible by"),
        ({"svea_vit": {"patch_size": 0}}, "svea_vit.patch_size must be a positive integer"),
        ({"fusion": "sum"}, "unknown encoder fusion"),
        ({"first_conv_stride": 3}, "first_conv_stride must be 1 or 2"),
        ({"transformer": {"depth": 0}}, "transformer.depth must be a positive integer"),
        ({"feature_dim": -5}, "feature_dim must be a positive integer"),
        ({"tokenizer_filters": 0}, "tokenizer_filters must be a positive integer"),
        ({"transformer": {"mlp_ratio": 0.0}}, "mlp_ratio must be > 0"),
    ],
)
def test_bad_config_values_raise_dcct_error(overrides, message):
    """A nested section's bad value is refused when the section is built, with its dotted name."""
    with pytest.raises(DcctError, match=message):
        dataclasses.replace(
            TINY,
            **{
                k: dataclasses.replace(getattr(TINY, k), **v) if isinstance(v, dict) else v
                for k, v in overrides.items()
            },
        )


@pytest.mark.parametrize(
    ("kind", "size", "message"),
    [
        ("lite_vit", 2, "too small for a 2-block conv tokenizer"),
        ("cnn_only", 2, "too small for a 2-block conv tokenizer"),
        ("svea_cnn", 42, "too small for the 11-layer SVEA CNN"),
        ("ferm_cnn", 14, "too small for the 4-layer FERM CNN"),
        ("patch_vit16", 15, "smaller than the patch size 16"),
        ("svea_vit", 7, "smaller than SVEA's ViT patch size 8"),
        ("lite_vit", 0, "image_size must be a positive integer"),
    ],
)
def test_images_too_small_raise_dcct_error(kind, size, message):
    with pytest.raises(DcctError, match=message):
        build(kind, size=size)


def test_smallest_accepted_cnn_sizes_work():
    assert build("svea_cnn", size=43)(random_obs(ALL_VIEWS, size=43)).shape == (3, TINY.feature_dim)
    assert build("ferm_cnn", size=15)(random_obs(ALL_VIEWS, size=15)).shape == (3, TINY.feature_dim)


def test_unknown_method_and_kind_raise_dcct_error():
    with pytest.raises(DcctError, match="unknown method"):
        get_method("dcct-7view")
    with pytest.raises(DcctError, match="unknown encoder kind"):
        make_encoder_of_kind("resnet", ALL_VIEWS, SIZE, TINY)
    with pytest.raises(DcctError, match="saliency view needs the eye_to_hand"):
        make_encoder(METHODS["dcct"], SIZE, TINY, views=["saliency"])


@pytest.mark.parametrize("kind", ["lite_vit", "ferm_cnn"])
def test_observations_that_do_not_fit_raise_dcct_error(kind):
    encoder = build(kind)
    obs = random_obs(ALL_VIEWS)
    with pytest.raises(DcctError, match="has no 'saliency' view"):
        encoder({v: x for v, x in obs.items() if v != "saliency"})
    with pytest.raises(DcctError, match="crop to the encoder's image_size"):
        encoder(random_obs(ALL_VIEWS, size=SIZE + 8))


def test_tokenizer_is_eq2_conv_relu_maxpool_in_value_and_gradient():
    """The tokenizer computes Conv -> MaxPool -> ReLU; it must equal eq. 2's Conv -> ReLU -> MaxPool."""
    torch.manual_seed(0)
    tokenizer = ConvTokenizer(3, 28, embed_dim=8, num_layers=2, hidden_filters=4, first_conv_stride=1)
    convs = [copy.deepcopy(m) for m in tokenizer.modules() if isinstance(m, nn.Conv2d)]
    reference = nn.Sequential(*[layer for conv in convs for layer in (conv, nn.ReLU(), nn.MaxPool2d(3, 2, 1))])
    x = torch.rand(5, 3, 28, 28)
    ours = tokenizer(x)
    theirs = reference(x).flatten(2).transpose(1, 2)
    torch.testing.assert_close(ours, theirs)
    weights = torch.randn_like(ours)
    (ours * weights).sum().backward()
    (theirs * weights).sum().backward()
    ours_grads = [m.weight.grad for m in tokenizer.modules() if isinstance(m, nn.Conv2d)]
    for mine, ref in zip(ours_grads, [c.weight.grad for c in convs], strict=True):
        torch.testing.assert_close(mine, ref)


@pytest.mark.parametrize("kind", KINDS)
def test_output_does_not_depend_on_input_memory_layout(kind):
    """Encoders run their convs in channels_last; NCHW, channels_last and sliced inputs give the same features."""
    torch.manual_seed(0)
    encoder = build(kind, ALL_VIEWS if kind in LATE_FUSION_KINDS else ("eye_in_hand", "eye_to_hand"), TINY, SIZE)
    obs = random_obs(encoder.views, 3, SIZE + 4)
    sliced = {v: x[:, :, 2 : 2 + SIZE, 2 : 2 + SIZE] for v, x in obs.items()}  # a centre crop is a strided view
    nchw = {v: x.contiguous() for v, x in sliced.items()}
    nhwc = {v: x.contiguous(memory_format=torch.channels_last) for v, x in sliced.items()}
    expected = encoder(nchw)
    torch.testing.assert_close(encoder(nhwc), expected)
    torch.testing.assert_close(encoder(sliced), expected)
    torch.testing.assert_close(encoder({v: x.float() / 255 for v, x in nchw.items()}), expected)


def test_conv_tokens_come_out_contiguous():
    tokenizer = ConvTokenizer(3, 28, embed_dim=8, num_layers=2, hidden_filters=4)
    assert tokenizer(torch.rand(2, 3, 28, 28)).is_contiguous()


def test_one_stream_class_for_conv_and_patch_tokens_and_old_patch_checkpoints_load():
    lite, patch = build("lite_vit"), build("patch_vit8")
    assert {type(s) for s in lite.streams.values()} == {type(s) for s in patch.streams.values()}
    # a state dict from before the merge named the patch embedding `embedding`
    old = {k.replace(".tokenizer.", ".embedding."): v.clone() for k, v in patch.state_dict().items()}
    assert any(".embedding." in k for k in old)
    fresh = build("patch_vit8")
    fresh.load_state_dict(old)
    for key, value in patch.state_dict().items():
        assert torch.equal(fresh.state_dict()[key], value)
