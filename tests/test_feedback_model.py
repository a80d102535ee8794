"""The exercise-feedback model (thesis chapter 6), its loss and training loop, and its metrics."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from humomo import _core  # noqa: E402
from humomo.eval.feedback import (  # noqa: E402
    CLASS_NAMES,
    binary_accuracy,
    class_accuracy,
    class_index,
    correct_class,
    correction_success,
    load_feedback_checkpoint,
    retrieval_baseline,
    run_model,
    soft_dtw_divergences,
)
from humomo.models import count_parameters  # noqa: E402
from humomo.models.feedback import (  # noqa: E402
    MIN_FRAMES,
    VARIANTS,
    FeedbackGCN,
    build_feedback_model,
    dct_analysis,
    dct_synthesis,
    random_other_class,
)
from humomo.train.feedback import (  # noqa: E402
    FeedbackConfig,
    feedback_data,
    feedback_loss,
    guidance_loss,
    prepare_uiprmd,
    split_subjects,
    train_feedback,
)

from conftest import torch_one_thread  # noqa: E402

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "uiprmd"
needs_data = pytest.mark.skipif(not (DATA / "uiprmd_kinect_joints.npz").exists(), reason="shared/data/uiprmd not present")

one_thread = pytest.fixture(autouse=True)(torch_one_thread)

#: Parameters with the defaults (22 Kinect joints, 20 classes, 25 coefficients, hidden 256).
PARAMS = {
    "full": 517_976,
    "separated-classifier-simple": 91_905,
    "separated-classifier": 88_732,
    "separated-corrector": 471_345,
    "combined-no-feedback": 515_273,
    "combined-random-feedback": 517_976,
    "combined-no-smoothness": 517_976,
}


def _batch(B=3, T=40, J=22, seed=0):
    g = torch.Generator().manual_seed(seed)
    x = torch.randn(B, T, J, 3, generator=g, dtype=torch.float32) * 200.0
    L = torch.tensor([T] + [max(MIN_FRAMES, T - 7 * i) for i in range(1, B)])
    return x, L


def _wake_corrector(m: FeedbackGCN) -> FeedbackGCN:
    """Random corrector output weights (they start at zero: the untrained corrector is the identity)."""
    torch.manual_seed(1)
    m.gc_out.reset_parameters()
    return m


# --------------------------------------------------------------------------- model


@pytest.mark.parametrize("dct", ["time", "time+joints"])
@pytest.mark.parametrize("variant", sorted(VARIANTS))
def test_shapes_and_parameter_counts(variant, dct):
    m = build_feedback_model(variant, dct=dct).eval()
    assert count_parameters(m) == PARAMS[variant]  # the node DCT is a buffer, not a parameter
    x, L = _batch()
    out = m(x, L)
    if m.has_classifier:
        assert out.log_probs.shape == (3, 20)
        assert torch.allclose(out.log_probs.exp().sum(1), torch.ones(3), atol=1e-5)
    else:
        assert out.log_probs is None
    if m.has_corrector:
        assert out.corrected.shape == x.shape
        assert (out.corrected[1, L[1]:] == 0).all()
        # untrained corrector = identity (zero-initialised output layer)
        assert torch.allclose(out.corrected[0], x[0], atol=1e-3)
    else:
        assert out.corrected is None
    assert (out.feedback is not None) == (m.fb is not None if m.has_corrector else False)


def test_parameter_counts_match_the_original_computation():
    # At EC3D's size (19 joints = 57 nodes, 12 classes): the original GCN_class_simple has 68,725
    # parameters, GCN_corr 445,169 (of which its unused attention head gcatt: 256 + 57*57 + 1), and
    # GCN_corr_class_ours 493,234 (unused: gcin2 9,905, gcout_class 9,674, gcatt 3,507).
    cnt = {v: count_parameters(build_feedback_model(v, joints=19, classes=12)) for v in VARIANTS}
    assert cnt["separated-classifier-simple"] == 68_725
    assert cnt["separated-corrector"] == 445_169 - (256 + 57 * 57 + 1)
    assert cnt["full"] == 493_234 - (9_905 + 9_674 + 3_507)


def test_min_frames_is_the_preprocessing_minimum():
    from humomo.data.skeletons import MIN_FRAMES as DATA_MIN

    assert MIN_FRAMES == DATA_MIN


@pytest.mark.parametrize("T", [10, 25, 37])
def test_dct_round_trip_and_basis(T):
    g = torch.Generator().manual_seed(T)
    x = torch.randn(2, T + 5, 4, generator=g, dtype=torch.float64)
    L = torch.tensor([T, T - 3])
    coef = dct_analysis(x, L, dct_n=T)
    back = dct_synthesis(coef, L, T + 5)
    for b in range(2):
        n = int(L[b])
        np.testing.assert_allclose(back[b, :n].numpy(), x[b, :n].numpy(), atol=1e-10)
        assert (back[b, n:] == 0).all()
        d = np.asarray(_core.dct_matrix(n))  # the Rust core's orthonormal DCT-II
        np.testing.assert_allclose(coef[b, :n].numpy(), d @ x[b, :n].numpy() / np.sqrt(n), atol=1e-10)
        assert (coef[b, n:] == 0).all()
    # float32, as the model runs: the integer-reduced cosine argument keeps it accurate
    c32 = dct_analysis(x.float(), L, dct_n=T)
    np.testing.assert_allclose(c32.double().numpy(), coef.numpy(), atol=1e-5)


@pytest.mark.parametrize("dct", ["time", "time+joints"])
@torch.no_grad()
def test_model_encode_decode_round_trip(dct):
    m = FeedbackGCN(dct=dct, dct_n=30)
    x, L = _batch(T=30)
    L = torch.tensor([30, 30, 30])
    coef = m.encode(x, L)
    assert coef.shape == (3, 66, 30)
    np.testing.assert_allclose(m.decode(coef, L, 30).numpy(), x.numpy(), atol=2e-2)  # mm, float32
    if dct == "time+joints":  # the node axis is transformed too
        plain = FeedbackGCN(dct="time", dct_n=30).encode(x, L)
        np.testing.assert_allclose((m.node_dct.T @ coef).numpy(), plain.numpy(), atol=1e-4)


@torch.no_grad()
def test_padding_and_batching_do_not_change_the_output():
    m = _wake_corrector(build_feedback_model("full")).eval()
    x, L = _batch(B=3, T=50)
    padded = x.clone()
    padded[1, int(L[1]):] = float("nan")  # beyond the length: ignored
    full = m(padded, L)
    for b in range(3):
        n = int(L[b])
        one = m(x[b:b + 1, :n], L[b:b + 1])
        np.testing.assert_allclose(full.log_probs[b].numpy(), one.log_probs[0].numpy(), atol=1e-5)
        np.testing.assert_allclose(full.corrected[b, :n].numpy(), one.corrected[0].numpy(), atol=1e-3)


@torch.no_grad()
def test_feedback_reaches_the_corrector_only_with_a_feedback_channel():
    x, L = _batch()
    a, b = torch.tensor([0, 1, 2]), torch.tensor([5, 7, 19])
    full = _wake_corrector(build_feedback_model("full")).eval()
    with torch.no_grad():
        full.fb.weight.normal_()
    oa, ob = full(x, L, a), full(x, L, b)
    assert torch.equal(oa.feedback, a) and torch.equal(ob.feedback, b)
    assert not torch.allclose(oa.corrected, ob.corrected)
    assert torch.equal(oa.log_probs, ob.log_probs)  # the label never reaches the classifier
    # without labels, the prediction is fed (at test time)
    assert torch.equal(full(x, L).feedback, full(x, L).log_probs.argmax(1))
    nofb = _wake_corrector(build_feedback_model("combined-no-feedback")).eval()
    assert nofb.fb is None
    assert torch.equal(nofb(x, L, a).corrected, nofb(x, L, b).corrected)
    assert nofb(x, L).feedback is None


def test_random_feedback_is_always_a_wrong_label():
    m = build_feedback_model("combined-random-feedback").eval()
    x, L = _batch(B=8)
    g = torch.Generator().manual_seed(0)
    fed, pred = [], []
    for _ in range(20):
        out = m(x, L, generator=g)
        fed.append(out.feedback)
        pred.append(out.log_probs.argmax(1))
    fed, pred = torch.cat(fed), torch.cat(pred)
    assert (fed != pred).all()
    assert len(set(fed.tolist())) > 10
    # teacher forcing still uses the given labels
    lab = torch.arange(8)
    assert torch.equal(m(x, L, lab).feedback, lab)
    r = random_other_class(torch.full((4000,), 3), 20, torch.Generator().manual_seed(1))
    assert 3 not in r.tolist() and sorted(set(r.tolist())) == [c for c in range(20) if c != 3]


def test_options_are_checked():
    with pytest.raises(ValueError, match="feedback"):
        FeedbackGCN(architecture="corrector", feedback="label")
    with pytest.raises(ValueError, match="dct"):
        FeedbackGCN(dct="joints")
    with pytest.raises(ValueError, match="hidden"):
        FeedbackGCN(hidden=33)
    with pytest.raises(ValueError, match="variant"):
        build_feedback_model("ours")
    assert FeedbackGCN(architecture="classifier").hparams["feedback"] == "none"
    m = build_feedback_model("separated-classifier", dct="time+joints", hidden=64)
    assert FeedbackGCN(**m.hparams).hparams == m.hparams


def test_bad_input_raises_value_error_naming_the_argument():
    m = build_feedback_model("full").eval()
    x, L = _batch()
    with pytest.raises(ValueError, match=r"positions: expected shape \(batch, frames, 22, 3\)"):
        m(torch.zeros(2, 30, 17, 3))
    with pytest.raises(ValueError, match="positions"):
        m(torch.zeros(2, 30, 66))
    with pytest.raises(ValueError, match=f"positions: 5 frames; a repetition needs at least {MIN_FRAMES}"):
        m(torch.zeros(1, 5, 22, 3))
    with pytest.raises(ValueError, match="lengths: a repetition of 4 frames"):
        m(x, torch.tensor([40, 4, 20]))
    with pytest.raises(ValueError, match="lengths: 41 frames"):
        m(x, torch.tensor([41, 30, 20]))
    bad = x.clone()
    bad[2, 3, 7, 1] = float("nan")
    with pytest.raises(ValueError, match="positions: NaN or infinite value in repetition 2, frame 3, joint 7"):
        m(bad, L)
    with pytest.raises(ValueError, match="feedback_labels"):
        m(x, L, torch.tensor([0, 1, 20]))
    with pytest.raises(TypeError, match="positions"):
        m(np.zeros((1, 30, 22, 3)))


# --------------------------------------------------------------------------- loss


@torch.no_grad()
def test_loss_terms():
    m = build_feedback_model("full").eval()
    x, L = _batch()
    out = m(x, L)
    batch = dict(positions=x, lengths=L, labels=torch.tensor([0, 1, 2]), targets=x, target_lengths=L)
    loss, parts = feedback_loss(out, batch)
    # identity corrector, target = input: divergence 0
    assert abs(parts["dtw"]) < 1e-3
    assert parts["loss"] == pytest.approx(parts["nll"] + parts["dtw"] + 1e-3 * parts["smooth"], rel=1e-5)
    # smoothness: mean squared frame step in metres over each repetition's own frames
    d = (x[0, 1:] - x[0, :-1]).flatten(1) * 1e-3
    _, p0 = feedback_loss(m(x[:1], L[:1]), {k: v[:1] for k, v in batch.items()})
    assert p0["smooth"] == pytest.approx(float(d.pow(2).mean()), rel=1e-4)
    shifted = dict(batch, targets=x + 50.0)
    _, p2 = feedback_loss(out, shifted, smooth_weight=0.0)
    assert p2["dtw"] > 1.0 and p2["loss"] == pytest.approx(p2["nll"] + p2["dtw"], rel=1e-5)
    _, p3 = feedback_loss(out, batch, correct=False)
    assert "dtw" not in p3 and p3["loss"] == pytest.approx(p3["nll"])


def test_classify_positions_matches_forward():
    m = _wake_corrector(build_feedback_model("full")).eval()
    x, L = _batch()
    with torch.no_grad():
        assert torch.allclose(m.classify_positions(x, L), m(x, L).log_probs, atol=1e-6)
    with pytest.raises(ValueError, match="no classifier"):
        build_feedback_model("separated-corrector").classify_positions(x, L)


def test_guidance_loss_trains_the_corrector_not_the_classifiers_reading():
    m = _wake_corrector(build_feedback_model("full")).train()
    x, L = _batch()
    labels = torch.tensor([1, 2, 7])  # incorrect m1, correct m2, incorrect m4
    out = m(x, L, labels)
    g = guidance_loss(m, out.corrected, L, labels)
    assert m.training and all(p.requires_grad for p in m.parameters())  # mode and flags restored
    with torch.no_grad():  # the frozen classifier's NLL against each movement's correct class
        ref = torch.nn.functional.nll_loss(m.eval().classify_positions(out.corrected, L), torch.tensor([0, 2, 6]))
    m.train()
    assert float(g) == pytest.approx(float(ref), rel=1e-5)
    m.zero_grad()
    g.backward()
    classifier = ("pool", "conv", "gc_cls", "bn_cls", "lin")
    for name, p in m.named_parameters():
        got = p.grad is not None and bool(p.grad.abs().sum() > 0)
        if name.split(".")[0] in classifier:
            assert not got, f"{name}: the guidance must not train the classifier"
        elif name.startswith(("gc_out", "blocks")):
            assert got, f"{name}: the corrector must learn from the guidance"
    # a few corrector steps on the guidance alone raise the correct class's score
    opt = torch.optim.Adam([p for n, p in m.named_parameters() if n.startswith(("gc_out", "blocks"))], lr=3e-2)
    first = float(g)
    for _ in range(40):
        g = guidance_loss(m, m(x, L, labels).corrected, L, labels)
        opt.zero_grad()
        g.backward()
        opt.step()
    assert float(g) < 0.5 * first


# --------------------------------------------------------------------------- data, training


def test_cross_subject_folds():
    tested = []
    for k in range(5):
        tr, va, te = split_subjects("cross-subject", k)
        assert len(te) == 2 and len(va) == 1 and len(tr) == 7
        assert not (set(tr) & set(va)) and not (set(tr) & set(te)) and not (set(va) & set(te))
        assert all(s % 5 == k for s in te)  # EGCN's cv_cs
        tested += te
    assert sorted(tested) == list(range(1, 11))
    assert split_subjects("single") == (tuple(range(1, 9)), (9,), (10,))
    # the smoothness ablation is a loss option of the full model
    assert FeedbackConfig(variant="combined-no-smoothness").smooth_weight == 0.0
    assert FeedbackConfig().smooth_weight == 1e-3 and FeedbackConfig(smooth_weight=0.5).smooth_weight == 0.5
    assert VARIANTS["combined-no-smoothness"][0] == VARIANTS["full"][0]
    with pytest.raises(ValueError, match="fold"):
        split_subjects("cross-subject", 5)
    with pytest.raises(ValueError, match="protocol"):
        FeedbackConfig(protocol="random")


@pytest.fixture(scope="module")
def small():
    if not (DATA / "uiprmd_kinect_joints.npz").exists():
        pytest.skip("shared/data/uiprmd not present")
    prep = prepare_uiprmd(DATA, movements=[1, 7], subjects=[1, 2, 3])
    return feedback_data(prep, train_subjects=[1, 2], val_subjects=[3], test_subjects=[])


@needs_data
def test_real_data_splits(small):
    assert len(small.train) == 2 * 2 * 20 and len(small.val) == 2 * 20 and len(small.test) == 0
    tr = small.train
    for i, (k, t) in enumerate(zip(tr.keys, tr.target_keys)):
        assert t.correct and t.subject == k.subject and t.movement == k.movement
        assert (t == k) == bool(k.correct)
        assert tr.labels[i] == class_index(k.movement, k.correct)
        n = tr.lengths[i]
        assert (tr.positions[i, n:] == 0).all() and np.abs(tr.positions[i, :n, 0]).max() == 0  # root at 0
    with pytest.raises(ValueError, match="val_subjects"):
        feedback_data(prepare_uiprmd(DATA, movements=[1], subjects=[1, 2]), train_subjects=[1, 2], val_subjects=[2])


def _cfg(**kw):
    base = dict(variant="full", model_kwargs=dict(hidden=32), movements=[1, 7], train_subjects=[1, 2],
                val_subjects=[3], test_subjects=[], epochs=6, batch_size=16, lr=0.01, seed=0, progress=False)
    return FeedbackConfig(**{**base, **kw})


@needs_data
def test_short_training_on_real_data_lowers_the_loss(small, tmp_path):
    res = train_feedback(_cfg(), tmp_path / "run", data=small, log=lambda s: None)
    h = res.history
    assert len(h) == 6 and res.best.exists() and (tmp_path / "run" / "log.csv").exists()
    assert h[-1]["train_loss"] < 0.8 * h[0]["train_loss"]
    assert h[-1]["train_dtw"] < h[0]["train_dtw"]
    assert h[-1]["train_nll"] < h[0]["train_nll"]
    assert {r["teacher"] for r in h} <= {0.0, 1.0}  # curriculum="epoch": one draw per epoch
    model, meta = load_feedback_checkpoint(res.best)
    assert meta["epoch"] == res.best_epoch and meta["config"]["variant"] == "full"
    pred = run_model(model, small.val.positions, small.val.lengths)
    assert pred["log_probs"].shape == (40, 20) and pred["corrected"].shape == small.val.positions.shape
    assert pred["judge_log_probs"].shape == (40, 20)
    lines = (tmp_path / "run" / "log.csv").read_text().splitlines()
    assert lines[0].startswith("epoch,train_loss") and len(lines) == 7
    with pytest.raises(ValueError, match="already holds a run"):
        train_feedback(_cfg(), tmp_path / "run", data=small, log=lambda s: None)


@needs_data
def test_resume_is_bit_identical(small, tmp_path):
    cfg = _cfg(epochs=2, checkpoint_every=2, variant="combined-random-feedback", curriculum="batch")
    ref = train_feedback(cfg, tmp_path / "a", data=small, log=lambda s: None)

    class Stop(Exception):
        pass

    def stop(epoch, step, loss):
        if epoch == 1 and step == 2:  # after the checkpoint at step 2 of epoch 2
            raise Stop

    with pytest.raises(Stop):
        train_feedback(cfg, tmp_path / "b", data=small, on_step=stop, log=lambda s: None)
    res = train_feedback(cfg, tmp_path / "b", data=small, resume=True, log=lambda s: None)
    for k, v in ref.model.state_dict().items():
        assert torch.equal(v, res.model.state_dict()[k]), k
    strip = [{k: v for k, v in r.items() if k != "seconds"} for r in res.history]
    assert strip == [{k: v for k, v in r.items() if k != "seconds"} for r in ref.history]
    with pytest.raises(ValueError, match="resume: the configuration differs"):
        train_feedback(_cfg(epochs=2, checkpoint_every=2, lr=0.02), tmp_path / "b", data=small, resume=True,
                       log=lambda s: None)


# --------------------------------------------------------------------------- metrics


def test_class_labels():
    assert class_index(1, True) == 0 and class_index(1, False) == 1 and class_index(10, False) == 19
    assert correct_class(7) == 12 and CLASS_NAMES[13] == "m07 incorrect"
    with pytest.raises(ValueError, match="movement"):
        class_index(11, True)


def test_classification_metrics():
    y = np.array([0, 0, 1, 1, 2, 3, 3, 3])
    p = np.array([0, 1, 1, 1, 3, 3, 3, 0])
    acc = class_accuracy(y, p)
    assert acc.per_class[:4].tolist() == [0.5, 1.0, 0.0, pytest.approx(2 / 3)]
    assert np.isnan(acc.per_class[4:]).all() and acc.counts[:4].tolist() == [2, 2, 1, 3]
    assert acc.macro == pytest.approx((0.5 + 1 + 0 + 2 / 3) / 4) and acc.micro == pytest.approx(5 / 8)
    # binary: movement given (the likelier of its two classes) vs the 20-way argmax's bit
    lp = np.full((2, 20), -10.0)
    lp[0, 5] = -1.0   # movement 1, correct; argmax says movement 3 incorrect
    lp[0, 0] = -2.0
    lp[1, 3] = -1.0   # movement 2, incorrect: right on both rules
    b = binary_accuracy(lp, [0, 3])
    assert b["per_movement"] == {1: 1.0, 2: 1.0} and b["mean"] == 1.0
    assert binary_accuracy(lp, [0, 3], rule="argmax")["pooled"] == 0.5
    # correction success: the judge puts the corrected repetition into its movement's correct class
    j = np.full((3, 20), -10.0)
    j[0, 0] = 0.0   # movement 1 incorrect -> correct: success
    j[1, 3] = 0.0   # movement 2 incorrect -> still incorrect
    j[2, 4] = 0.0   # movement 3 correct -> stays correct: success (correct inputs count, as the original)
    s = correction_success(j, [1, 3, 4])
    assert s.per_class[[1, 3, 4]].tolist() == [1.0, 0.0, 1.0] and s.micro == pytest.approx(2 / 3)


def test_soft_dtw_divergences_and_retrieval():
    rng = np.random.default_rng(0)
    a = [rng.normal(size=(30, 22, 3)) * 100, rng.normal(size=(25, 22, 3)) * 100]
    d = soft_dtw_divergences(a, a)
    np.testing.assert_allclose(d, 0.0, atol=1e-9)
    d2 = soft_dtw_divergences(a, a[::-1])
    assert (d2 > 0).all() and d2[0] == pytest.approx(d2[1])
    # divergence in metres against the kernel directly
    x, y = a[0].reshape(30, -1) * 1e-3, a[1].reshape(25, -1) * 1e-3
    sd = lambda p, q: _core.soft_dtw(p, q, gamma=0.01)  # noqa: E731
    assert d2[0] == pytest.approx(sd(x, y) - 0.5 * (sd(x, x) + sd(y, y)), rel=1e-9)
    # retrieval: nearest correct repetition of the same movement only
    base = rng.normal(size=(20, 22, 3)) * 100
    pool = [base + 1.0, base + 0.1, base + 0.5, rng.normal(size=(22, 22, 3)) * 100]
    pool_labels = [0, 1, 2, 0]  # m01 correct, m01 incorrect (never retrieved), m02 correct, m01 correct
    idx, dist = retrieval_baseline([base, base], [1, 3], pool, pool_labels)
    assert idx.tolist() == [0, 2] and (dist > 0).all()
    with pytest.raises(ValueError, match="pool"):
        retrieval_baseline([base], [5], pool, pool_labels)


@needs_data
def test_evaluate_feedback_identity_corrector_and_retrieval(small):
    from humomo.eval.feedback import evaluate_feedback

    torch.manual_seed(0)
    model = build_feedback_model("full", hidden=32).eval()  # untrained: the corrector is the identity
    rep = evaluate_feedback(model, small.val, small.train)
    n = len(small.val)
    np.testing.assert_allclose(rep.dtw["input_to_output"], 0.0, atol=1e-6)
    np.testing.assert_allclose(rep.dtw["output_to_target"], rep.dtw["input_to_target"], rtol=1e-4, atol=1e-6)
    cor = np.array([k.correct for k in small.val.keys])
    assert (rep.dtw["input_to_target"][cor] == 0).all() and (rep.dtw["input_to_target"][~cor] > 0).all()
    # the retrieval baseline returns correct training repetitions of the same movement
    got = [small.train.keys[i] for i in rep.info["retrieved"]]
    assert all(g.correct and g.movement == k.movement and g.subject in (1, 2) for g, k in zip(got, small.val.keys))
    assert (rep.dtw["input_to_retrieval"] > 0).all()
    assert rep.twenty_way.counts.sum() == n and set(rep.binary["per_movement"]) == {1, 7}
    assert rep.retrieval_success is not None and rep.success is not None
    t2, t3 = rep.table_6_2(), rep.table_6_3()
    assert t2.count("\n") == 2 + 4 and "| m07 | incorrect | 10 |" in t2
    assert "input-network" in t3 and "average (macro)" in t3
    assert set(rep.summary()) >= {"acc20_macro", "binary_mean", "success_macro", "dtw_input_to_output"}


@needs_data
def test_cli_train_and_eval(tmp_path, capsys):
    from humomo.train.__main__ import main

    out = tmp_path / "cli"
    args = ["feedback", "--data", str(DATA), "--out", str(out), "--movements", "7", "--hidden", "16", "--epochs", "1",
            "--batch-size", "32", "--protocol", "single", "--no-progress"]
    assert main(args) == 0
    assert (out / "best.pt").exists()
    assert main(["feedback-eval", "--checkpoint", str(out / "best.pt"), "--data", str(DATA),
                 "--out", str(tmp_path / "t.md")]) == 0
    text = (tmp_path / "t.md").read_text()
    assert "test subjects [10]" in text and "| m07 | correct | 10 |" in text
    assert main(["feedback", "--data", str(tmp_path / "nope"), "--out", str(tmp_path / "x")]) == 2
    assert "--data" in capsys.readouterr().err


@needs_data
def test_separated_corrector_is_judged_by_another_model(small):
    from humomo.eval.feedback import evaluate_feedback

    torch.manual_seed(0)
    corrector = build_feedback_model("separated-corrector", hidden=16).eval()
    judge = build_feedback_model("separated-classifier", hidden=16).eval()
    rep = evaluate_feedback(corrector, small.val, small.train, judge=judge)
    assert rep.twenty_way is None and rep.success is not None and rep.retrieval_success is not None
    own = evaluate_feedback(corrector, small.val, small.train)
    assert own.success is None and own.retrieval_success is None and "input_to_output" in own.dtw
