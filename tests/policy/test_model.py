"""The ACT network: shapes, deterministic initialisation, the CVAE loss and that it learns."""

from __future__ import annotations

import pytest

torch = pytest.importorskip("torch")

from demoforge.policy.act.config import ACTConfig  # noqa: E402
from demoforge.policy.act.model import ACTModel, cvae_loss  # noqa: E402

TINY = ACTConfig(
    chunk_size=5, d_model=32, n_heads=2, dim_feedforward=64, n_encoder_layers=1,
    n_decoder_layers=1, n_vae_layers=1, latent_dim=4, dropout=0.0, kl_weight=1.0,
)  # fmt: skip


def _model(config: ACTConfig = TINY, seed: int = 0, state_dim: int = 7, action_dim: int = 3):
    return ACTModel(config, state_dim, action_dim, torch.Generator().manual_seed(seed))


def test_shapes_in_training_and_inference() -> None:
    model = _model()
    g = torch.Generator().manual_seed(1)
    state = torch.randn(4, 7, generator=g)
    chunk = torch.randn(4, 5, 3, generator=g)
    pad = torch.zeros(4, 5, dtype=torch.bool)
    pad[0, 3:] = True
    out = model(state, chunk, pad, generator=g)
    assert out.actions.shape == (4, 5, 3)
    assert out.mu is not None and out.mu.shape == (4, 4) and out.logvar is not None
    inference = model(state)
    assert inference.actions.shape == (4, 5, 3) and inference.mu is None


def test_image_tokens() -> None:
    config = ACTConfig(**{**TINY.to_dict(), "use_images": True, "image_size": 32})
    model = _model(config)
    images = torch.randint(0, 256, (2, 3, 48, 48), dtype=torch.uint8)  # resized inside
    assert model.image_encoder is not None and model.image_encoder.n_tokens == 4
    assert model(torch.randn(2, 7), images=images).actions.shape == (2, 5, 3)
    with pytest.raises(ValueError, match="this policy reads images"):
        model(torch.randn(2, 7))


def test_initialisation_comes_from_the_generator() -> None:
    a, b, c = _model(seed=3), _model(seed=3), _model(seed=4)
    for (name, pa), pb in zip(a.named_parameters(), b.parameters(), strict=True):
        assert torch.equal(pa, pb), name
    pairs = zip(a.parameters(), c.parameters(), strict=True)
    assert not all(torch.equal(pa, pc) for pa, pc in pairs)


def test_loss_ignores_padded_steps() -> None:
    model = _model()
    g = torch.Generator().manual_seed(0)
    state, chunk = torch.randn(3, 7, generator=g), torch.randn(3, 5, 3, generator=g)
    pad = torch.zeros(3, 5, dtype=torch.bool)
    pad[:, 4] = True
    out = model(state, chunk, pad, generator=torch.Generator().manual_seed(0))
    changed = chunk.clone()
    changed[:, 4] += 100.0
    assert torch.allclose(cvae_loss(out, chunk, pad, 1.0).l1, cvae_loss(out, changed, pad, 1.0).l1)
    with pytest.raises(ValueError, match="needs the posterior"):
        cvae_loss(model(state), chunk, pad, 1.0)


def test_cvae_loss_decreases_on_a_tiny_synthetic_dataset() -> None:
    torch.manual_seed(0)  # dropout is off; nothing else draws from the global RNG
    g = torch.Generator().manual_seed(0)
    model = _model()
    state = torch.randn(64, 7, generator=g)
    mixing = torch.randn(7, 15, generator=g) / 3
    chunk = (state @ mixing).reshape(64, 5, 3)  # the chunk is a function of the state
    pad = torch.zeros(64, 5, dtype=torch.bool)
    optimizer = torch.optim.AdamW(model.parameters(), lr=3e-3)
    losses = []
    for _ in range(150):
        terms = cvae_loss(model(state, chunk, pad, generator=g), chunk, pad, 0.1)
        optimizer.zero_grad()
        terms.total.backward()
        optimizer.step()
        losses.append(float(terms.total.detach()))
    assert losses[-1] < 0.3 * losses[0], losses[::25]
    with torch.no_grad():
        l1 = (model(state).actions - chunk).abs().mean()
    assert float(l1) < 0.5 * float(chunk.abs().mean())
