"""KP-GRU (humomo.models.kp_gru): shapes, step == forward, fed-back tokens as the original builds
them, scheduled sampling, noise, determinism, the loss (and that it lowers), bad input.

Tiny sizes (K = 20 clusters, width 32) on one thread: the whole file runs in seconds."""

from __future__ import annotations

import io
import warnings

import numpy as np
import pytest

torch = pytest.importorskip("torch")
from conftest import torch_one_thread  # noqa: E402

from humomo.data import keypose_tokens as kt  # noqa: E402
from humomo.models.kp_gru import (  # noqa: E402
    DURATION_CLASSES,
    KPGRU,
    LayerNormGRUCell,
    add_logit_noise,
    kp_gru_loss,
    supervision_weights,
    teacher_forcing_p,
)

_one_thread = pytest.fixture(autouse=True)(torch_one_thread)

K, H, D = 20, 32, 6


def _centres(seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).normal(scale=300.0, size=(K, D))


def _tokens(labels: np.ndarray, frames: np.ndarray, centres: np.ndarray, seed: int = 1,
            pose_noise: float = 20.0) -> tuple[torch.Tensor, torch.Tensor]:
    """Soft tokens of keyposes near the centres of ``labels`` with durations ``frames``."""
    rng = np.random.default_rng(seed)
    poses = centres[labels] + rng.normal(scale=pose_noise, size=labels.shape + (D,))
    lab = torch.as_tensor(kt.soft_distribution(poses, centres), dtype=torch.float32)
    dur = torch.as_tensor(kt.duration_targets(frames), dtype=torch.float32)
    return lab, dur


def _sequences(B: int, T: int, seed: int = 0, centres: np.ndarray | None = None):
    """(labels, durations) tokens (B, T, K) / (B, T, 5) of a deterministic Markov chain."""
    c = _centres() if centres is None else centres
    rng = np.random.default_rng(seed)
    perm = np.random.default_rng(123).permutation(K)
    labels = np.empty((B, T), np.int64)
    labels[:, 0] = rng.integers(0, K, size=B)
    for t in range(1, T):
        labels[:, t] = perm[labels[:, t - 1]]
    frames = kt.decode_duration(labels % DURATION_CLASSES)
    return _tokens(labels, frames, c, seed=seed + 1)


def _model(seed: int = 0, centres: bool = True) -> KPGRU:
    torch.manual_seed(seed)
    return KPGRU(K, H, centres=_centres() if centres else None)


def _split(tokens, t_obs: int):
    lab, dur = tokens
    return (lab[:, :t_obs], dur[:, :t_obs]), (lab[:, t_obs:], dur[:, t_obs:])


# --- shapes and equivalences ------------------------------------------------------------------


def test_step_shapes():
    m = _model()
    lab, dur = _sequences(4, 1)
    ll, dl, h = m.step((lab[:, 0], dur[:, 0]))
    assert ll.shape == (4, K) and dl.shape == (4, DURATION_CLASSES) and h.shape == (3, 4, H)
    ll2, dl2, h2 = m.step((lab[:, 0], dur[:, 0]), h)
    assert h2.shape == (3, 4, H) and not torch.equal(h2, h)
    # zeros are the default start state
    ll0, _, _ = m.step((lab[:, 0], dur[:, 0]), m.initial_hidden(4))
    torch.testing.assert_close(ll0, ll, rtol=0, atol=0)


def test_forward_shapes():
    m = _model()
    obs, fut = _split(_sequences(3, 10), 4)
    out = m(obs, fut)
    assert out.label_logits.shape == (3, 9, K) and out.duration_logits.shape == (3, 9, DURATION_CLASSES)
    assert out.hidden.shape == (3, 3, H)
    assert out.teacher_forced.tolist() == [True] * 9
    out = m(obs)
    assert out.label_logits.shape == (3, 4, K) and out.teacher_forced.shape == (4,)


def test_step_by_step_equals_forward():
    m = _model()
    tokens = _sequences(3, 8)
    obs, fut = _split(tokens, 3)
    out = m(obs, fut, teacher_forcing_p=1.0)
    h, ls, ds = None, [], []
    for t in range(7):
        ll, dl, h = m.step((tokens[0][:, t], tokens[1][:, t]), h)
        ls.append(ll)
        ds.append(dl)
    torch.testing.assert_close(out.label_logits, torch.stack(ls, 1), rtol=1e-6, atol=1e-6)
    torch.testing.assert_close(out.duration_logits, torch.stack(ds, 1), rtol=1e-6, atol=1e-6)
    torch.testing.assert_close(out.hidden, h, rtol=1e-6, atol=1e-6)


def test_cell_matches_the_original_four_map_form():
    """The fused cell equals the original's i2h / h2h / h_hat_W / h_hat_U formulation."""
    torch.manual_seed(0)
    cell = LayerNormGRUCell(7, 5)
    x, h = torch.randn(3, 7), torch.randn(3, 5)
    W, bW = cell.x2h.weight, cell.x2h.bias
    U, bU = cell.h2h.weight, cell.h2h.bias
    ln = torch.nn.functional.layer_norm
    i2h, h2h = x @ W[:10].T + bW[:10], h @ U[:10].T + bU[:10]
    gates = torch.sigmoid(ln(i2h, (10,)) + ln(h2h, (10,)))
    z, r = gates[:, :5], gates[:, 5:]
    hh = torch.tanh(ln(x @ W[10:].T + bW[10:], (5,)) + r * ln(h @ U[10:].T + bU[10:], (5,)))
    torch.testing.assert_close(cell(x, h), (1 - z) * h + z * hh)


def test_fed_back_tokens_are_the_originals():
    """p = 0: step s >= 1 reads the predicted argmax centre's soft distribution
    (keypose_tokens.label_distribution) and the re-categorised argmax duration."""
    m = _model()
    c = _centres()
    obs, fut = _split(_sequences(4, 6), 1)
    out = m(obs, fut, teacher_forcing_p=0.0)
    assert out.teacher_forced.tolist() == [True] + [False] * 4
    h = None
    x = (obs[0][:, 0], obs[1][:, 0])
    for s in range(5):
        ll, dl, h = m.step(x, h)
        torch.testing.assert_close(out.label_logits[:, s], ll, rtol=1e-5, atol=1e-5)
        lab = ll.argmax(1).numpy()
        frames = kt.decode_duration(dl.argmax(1).numpy())
        x = (torch.as_tensor(kt.label_distribution(lab, c), dtype=torch.float32),
             torch.as_tensor(kt.duration_targets(frames), dtype=torch.float32))
    # the original's quirk: class 4 (25 frames) is fed back as class 3's vector
    torch.testing.assert_close(m.duration_feedback[4], torch.tensor([0, 0, 0.1, 0.8, 0.1]))


def test_no_teacher_forcing_ignores_targets():
    m = _model()
    obs, fut = _split(_sequences(4, 8), 1)
    other = _split(_sequences(4, 8, seed=5), 1)[1]
    a = m(obs, fut, teacher_forcing_p=0.0)
    b = m(obs, other, teacher_forcing_p=0.0)
    torch.testing.assert_close(a.label_logits, b.label_logits, rtol=0, atol=0)
    torch.testing.assert_close(a.duration_logits, b.duration_logits, rtol=0, atol=0)
    # ... while with teacher forcing the targets are read
    c1 = m(obs, fut, teacher_forcing_p=1.0)
    c2 = m(obs, other, teacher_forcing_p=1.0)
    assert torch.equal(c1.label_logits[:, 0], c2.label_logits[:, 0])
    assert not torch.allclose(c1.label_logits[:, 1:], c2.label_logits[:, 1:])


def test_logit_noise_is_soft_distribution_noise():
    c = _centres()
    x = np.random.default_rng(2).normal(scale=300.0, size=(5, D))
    n = np.random.default_rng(3).normal(scale=0.1, size=(5, K))
    want = kt.soft_distribution(x, c, noise=n)
    got = add_logit_noise(torch.as_tensor(kt.soft_distribution(x, c)), torch.as_tensor(n))
    np.testing.assert_allclose(got.numpy(), want, rtol=1e-6, atol=1e-9)


def test_seeded_generator_is_deterministic():
    m = _model()
    obs, fut = _split(_sequences(4, 10), 3)

    def run(seed: int):
        g = torch.Generator().manual_seed(seed)
        return m(obs, fut, teacher_forcing_p=0.5, logit_noise=0.1, generator=g)

    a, b, d = run(7), run(7), run(8)
    torch.testing.assert_close(a.label_logits, b.label_logits, rtol=0, atol=0)
    assert torch.equal(a.teacher_forced, b.teacher_forced)
    assert not torch.allclose(a.label_logits, d.label_logits)


# --- loss -------------------------------------------------------------------------------------


def test_loss_values():
    torch.manual_seed(0)
    lt = torch.softmax(torch.randn(2, 3, K), -1)
    dt = torch.as_tensor(kt.duration_targets(np.array([[3, 12, 30], [6, 16, 25]])), dtype=torch.float32)
    dl = torch.randn(2, 3, DURATION_CLASSES)
    # KL is 0 at a perfect label fit: what is left is 0.1 x the duration cross-entropy
    dur_ce = -(dt * torch.log_softmax(dl, -1)).sum() / 2
    torch.testing.assert_close(kp_gru_loss(lt.log(), dl, lt, dt), 0.1 * dur_ce)
    ll = torch.randn(2, 3, K)
    full = kp_gru_loss(ll, dl, lt, dt)
    kl = (lt * (lt.log() - torch.log_softmax(ll, -1))).sum() / 2
    torch.testing.assert_close(full, kl + 0.1 * dur_ce)
    # masked steps contribute nothing, whatever they hold
    mask = torch.tensor([[True, True, False], [True, True, True]])
    bad = ll.clone()
    bad[0, 2] = float("nan")
    lt_bad = lt.clone()
    lt_bad[0, 2] = float("nan")
    w = mask.float()
    per = (lt * (lt.log() - torch.log_softmax(ll, -1))).sum(-1) - 0.1 * (dt * torch.log_softmax(dl, -1)).sum(-1)
    torch.testing.assert_close(kp_gru_loss(bad, dl, lt_bad, dt, mask=mask), (per * w).sum() / 2)
    # step weights
    sw = supervision_weights(3, 3)
    torch.testing.assert_close(sw, torch.tensor([0.0, 0.5, 1.0]))
    torch.testing.assert_close(kp_gru_loss(ll, dl, lt, dt, step_weights=sw), (per * sw).sum() / 2)
    # the hard cross-entropy term of the CMU recipe
    hard = -torch.log_softmax(ll, -1).gather(-1, lt.argmax(-1, keepdim=True)).sum() / 2
    torch.testing.assert_close(kp_gru_loss(ll, dl, lt, dt, hard_label_weight=1.0), full + hard)


def test_schedules():
    assert teacher_forcing_p(0) == pytest.approx(10 / 11)
    assert teacher_forcing_p(5) == pytest.approx(10 / 11)
    assert teacher_forcing_p(99) == pytest.approx(10 / (10 + np.exp(9.4)))
    np.testing.assert_allclose(supervision_weights(9, 7).numpy(), [0, 1 / 6, 2 / 6, 3 / 6, 4 / 6, 5 / 6, 1, 1, 1])
    assert supervision_weights(3, 1).tolist() == [1.0, 1.0, 1.0]


def test_loss_lowers():
    m = _model()
    tokens = _sequences(16, 10)
    obs, fut = _split(tokens, 3)
    lt, dt = tokens[0][:, 1:], tokens[1][:, 1:]
    opt = torch.optim.Adam(m.parameters(), lr=3e-3)
    g = torch.Generator().manual_seed(0)
    losses = []
    for _ in range(30):
        out = m(obs, fut, teacher_forcing_p=0.9, logit_noise=0.1, generator=g)
        loss = kp_gru_loss(out.label_logits, out.duration_logits, lt, dt)
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(loss.item())
    assert np.isfinite(losses).all()
    assert losses[-1] < 0.4 * losses[0], losses
    # ... and the model rolls the chain out on its own
    m.eval()
    with torch.no_grad():
        out = m(obs, fut, teacher_forcing_p=0.0)
    acc = (out.label_logits[:, 2:].argmax(-1) == tokens[0][:, 3:].argmax(-1)).float().mean()
    assert acc > 0.5, float(acc)


# --- export -----------------------------------------------------------------------------------


def test_step_exports_to_onnx():
    onnx = pytest.importorskip("onnx")  # noqa: F841
    ort = pytest.importorskip("onnxruntime")
    m = _model().eval()

    class Step(torch.nn.Module):
        def __init__(self, model):
            super().__init__()
            self.model = model

        def forward(self, labels, durations, hidden):
            return self.model.step((labels, durations), hidden)

    lab, dur = _sequences(3, 1)
    h = torch.randn(3, 3, H) * 0.1
    buf = io.BytesIO()
    with torch.no_grad(), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        torch.onnx.export(Step(m), (lab[:, 0], dur[:, 0], h), buf, dynamo=False, opset_version=17,
                          input_names=["labels", "durations", "hidden"],
                          output_names=["label_logits", "duration_logits", "hidden_out"],
                          dynamic_axes={n: {0: "batch"} for n in ("labels", "durations", "label_logits",
                                                                  "duration_logits")}
                          | {"hidden": {1: "batch"}, "hidden_out": {1: "batch"}})
    so = ort.SessionOptions()
    so.intra_op_num_threads = 1
    sess = ort.InferenceSession(buf.getvalue(), so, providers=["CPUExecutionProvider"])
    lab5, dur5 = _sequences(5, 1, seed=3)
    h5 = torch.randn(3, 5, H) * 0.1
    got = sess.run(None, {"labels": lab5[:, 0].numpy(), "durations": dur5[:, 0].numpy(), "hidden": h5.numpy()})
    with torch.no_grad():
        want = m.step((lab5[:, 0], dur5[:, 0]), h5)
    for g_, w_ in zip(got, want):
        np.testing.assert_allclose(g_, w_.numpy(), rtol=1e-4, atol=1e-5)


# --- bad input --------------------------------------------------------------------------------


def test_bad_input():
    m = _model()
    m_nc = _model(centres=False)
    (lab, dur) = _sequences(2, 5)
    obs, fut = _split((lab, dur), 2)
    nan = lab.clone()
    nan[1, 1, 3] = float("nan")
    cases = [
        (lambda: m.step((lab[:, 0, :-1], dur[:, 0])), ValueError, r"inputs\[0\]: expected shape \(\?, 20\)"),
        (lambda: m.step((lab[:, 0], dur[:, 0, :4])), ValueError, r"inputs\[1\]: expected shape \(2, 5\)"),
        (lambda: m.step((lab[:1, 0], dur[:, 0])), ValueError, r"inputs\[1\]"),
        (lambda: m.step((nan[:, 1], dur[:, 0])), ValueError, "NaN or inf"),
        (lambda: m.step((lab[:, 0], dur[:, 0]), torch.zeros(2, 2, H)), ValueError, r"hidden: expected shape \(3, 2, 32\)"),
        (lambda: m.step(lab[:, 0]), TypeError, "expected a pair"),
        (lambda: m.step((lab[:, 0].long(), dur[:, 0])), TypeError, "floating-point"),
        (lambda: m((lab[:, :0], dur[:, :0])), ValueError, "empty"),
        (lambda: m((nan, dur)), ValueError, r"sequence_inputs\[0\]: contains NaN"),
        (lambda: m(obs, (fut[0][:1], fut[1][:1])), ValueError, r"targets\[0\]: expected shape \(2, \?, 20\)"),
        (lambda: m(obs, fut, teacher_forcing_p=1.5), ValueError, "teacher_forcing_p"),
        (lambda: m(obs, fut, logit_noise=-0.1), ValueError, "logit_noise"),
        (lambda: m(obs, fut, logit_noise=float("nan")), ValueError, "logit_noise"),
        (lambda: m(obs, fut, generator=0), TypeError, "generator"),
        (lambda: m_nc(obs, fut, teacher_forcing_p=0.5), ValueError, "centres"),
        (lambda: KPGRU(1, H), ValueError, "clusters"),
        (lambda: KPGRU(K, 0), ValueError, "hidden_size"),
        (lambda: KPGRU(K, H, centres=np.zeros((K + 1, D))), ValueError, r"centres: expected shape \(20, D\)"),
        (lambda: KPGRU(K, H, centres=np.full((K, D), np.nan)), ValueError, "centres: contains NaN"),
        (lambda: KPGRU(K, H, temperature=0.0), ValueError, "temperature"),
    ]
    ll = torch.randn(2, 4, K)
    dl = torch.randn(2, 4, DURATION_CLASSES)
    lt, dt = lab[:, 1:], dur[:, 1:]
    nan_ll = ll.clone()
    nan_ll[0, 1, 2] = float("inf")
    cases += [
        (lambda: kp_gru_loss(ll[:, :3], dl, lt, dt), ValueError, r"duration_logits: expected shape \(2, 3, 5\)"),
        (lambda: kp_gru_loss(ll, dl, lt[..., :5], dt), ValueError, "label_targets_soft: expected shape"),
        (lambda: kp_gru_loss(ll[0], dl, lt, dt), ValueError, r"label_logits: expected shape \(\?, \?, \?\)"),
        (lambda: kp_gru_loss(nan_ll, dl, lt, dt), ValueError, "label_logits: NaN or inf at sequence 0, step 1"),
        (lambda: kp_gru_loss(ll, dl, -lt, dt), ValueError, "label_targets_soft: probabilities must be >= 0"),
        (lambda: kp_gru_loss(ll, dl, lt, dt, mask=torch.ones(2, 3)), ValueError, r"mask: expected a \(2, 4\)"),
        (lambda: kp_gru_loss(ll, dl, lt, dt, mask=torch.full((2, 4), 0.5)), ValueError, "mask"),
        (lambda: kp_gru_loss(ll, dl, lt, dt, step_weights=torch.ones(3)), ValueError, "step_weights"),
        (lambda: kp_gru_loss(ll, dl, lt, dt, duration_weight=-1.0), ValueError, "duration_weight"),
        (lambda: kp_gru_loss(ll.numpy(), dl, lt, dt), TypeError, "label_logits"),
        (lambda: supervision_weights(0, 7), ValueError, "steps"),
        (lambda: teacher_forcing_p(-1), ValueError, "epoch"),
    ]
    for fn, exc, pattern in cases:
        with pytest.raises(exc, match=pattern):
            fn()
