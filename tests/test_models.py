"""humomo.models: shapes, parameter counts, contracts, determinism, and the ONNX export
(onnxruntime parity with torch on real Human3.6M windows)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")
from conftest import torch_one_thread  # noqa: E402

from conftest import SHARED_DATA  # noqa: E402

from humomo.kinematics import H36M_USED_22  # noqa: E402
from humomo.models import (  # noqa: E402
    DCTGCN,
    KERNEL_PRESETS,
    TIMGCN,
    SiMLPe,
    build_model,
    count_parameters,
    predict_future,
    training_output,
)

H36M = SHARED_DATA / "h36m"
needs_h36m = pytest.mark.skipif(not (H36M / "h36m_expmap_25fps.npz").exists(), reason="shared Human3.6M data absent")


_one_thread = pytest.fixture(autouse=True)(torch_one_thread)

def _past(b: int, t: int, seed: int = 0) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    return torch.randn(b, t, 66, generator=g) * 200.0


def _jitter(model: torch.nn.Module, scale: float = 0.02, seed: int = 1) -> torch.nn.Module:
    """Move every parameter off its initialisation (siMLPe starts as the identity)."""
    g = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for p in model.parameters():
            p.add_(torch.randn(p.shape, generator=g) * scale)
    return model


# --------------------------------------------------------------------------- TIM-GCN


def test_tim_gcn_parameter_count_and_features():
    m = TIMGCN(10, 10)
    # 198 conv + 29,436 BN + 12 x 167,488 blocks + 4,480 final: the original's "2.04 M".
    assert count_parameters(m) == 2_043_970
    assert m.features == 223
    assert count_parameters(TIMGCN(10, 25)) == 2_043_970 + 223 * 15 + 15


@pytest.mark.parametrize("output_n", [10, 25])
def test_tim_gcn_shapes(output_n):
    m = TIMGCN(10, output_n).eval()
    x = _past(3, 10)
    y = m(x)
    assert y.shape == (3, 10 + output_n, 66)
    assert predict_future(m, x).shape == (3, output_n, 66)
    pred, a, b = training_output(m.train(), x)
    assert (a, b) == (0, 10 + output_n) and pred.shape == (3, 10 + output_n, 66)


def test_tim_gcn_presets():
    assert TIMGCN(10, 10, kernels="constant").features == 223
    m = TIMGCN(15, 10, kernels="5-10-15")
    assert m.features == 288
    assert m(_past(2, 15)).shape == (2, 25, 66)
    with pytest.raises(ValueError, match="last 15 frames"):
        TIMGCN(10, 10, kernels="5-10-15")
    with pytest.raises(ValueError, match="unknown preset"):
        TIMGCN(10, 10, kernels="nope")
    with pytest.raises(ValueError, match=r"kernels\[0\]"):
        TIMGCN(10, 10, kernels=[(5, 3, 7)])
    assert set(KERNEL_PRESETS) == {"tim", "5-10-15", "constant"}
    # Custom banks round-trip through hparams.
    c = TIMGCN(10, 10, kernels=[(10, 4, 3)])
    assert build_model("tim-gcn", **c.hparams).features == c.features == 10 + 4 * 8


def test_tim_gcn_residual_of_last_frame():
    """With the final layer zeroed, every output frame is the last observed frame."""
    m = TIMGCN(10, 10, num_stage=1).eval()
    with torch.no_grad():
        m.final.weight.zero_()
        m.final.bias.zero_()
    x = _past(2, 10)
    y = m(x)
    torch.testing.assert_close(y, x[:, -1:].expand(-1, 20, -1))


# --------------------------------------------------------------------------- DCT-GCN, siMLPe


def test_dct_gcn_shapes_and_count():
    m = DCTGCN(10, 10)
    assert count_parameters(m) == 2_547_580  # LTD's "2.55 M"
    x = _past(2, 10)
    assert m.eval()(x).shape == (2, 20, 66)
    assert DCTGCN(10, 25, num_stage=2).eval()(x).shape == (2, 35, 66)
    with pytest.raises(ValueError, match="dct_n"):
        DCTGCN(10, 10, dct_n=21)


def test_dct_gcn_dct_roundtrip():
    """With gc7 zeroed the GCN is the identity on the DCT coefficients, so the output is the
    padded input (last frame repeated): the DCT / inverse DCT pair is exact."""
    m = DCTGCN(10, 10, num_stage=1).eval()
    with torch.no_grad():
        m.gc7.weight.zero_()
        m.gc7.bias.zero_()
    x = _past(2, 10)
    want = torch.cat([x, x[:, -1:].expand(-1, 10, -1)], dim=1)
    torch.testing.assert_close(m(x), want, atol=2e-3, rtol=1e-5)


def test_simlpe_shapes_count_and_rollout():
    m = SiMLPe(50, 10)
    assert count_parameters(m) == 137_580  # "0.14 M"
    x = _past(2, 50)
    m.eval()
    # The near-zero initialisation predicts the last frame.
    torch.testing.assert_close(m(x), x[:, -1:].expand(-1, 10, -1), atol=1e-3, rtol=0)
    _jitter(m)
    long = SiMLPe(50, 25)
    long.load_state_dict(m.state_dict())
    long.eval()
    y10, y25 = m(x), long(x)
    assert y25.shape == (2, 25, 66)
    torch.testing.assert_close(y25[:, :10], y10)  # the first pass is the 10-frame model
    # The second pass sees the last 40 observed frames plus the first 10 predictions.
    torch.testing.assert_close(y25[:, 10:20], m.step_forward(torch.cat([x[:, 10:], y10], 1)))
    pred, a, b = training_output(long, x)
    assert (a, b) == (50, 60) and pred.shape == (2, 10, 66)
    assert count_parameters(SiMLPe(50, 10, layernorm=False)) == 137_580 - 48 * 132


# --------------------------------------------------------------------------- contracts


@pytest.mark.parametrize("name", ["tim-gcn", "dct-gcn", "simlpe"])
def test_eval_mode_is_deterministic_and_train_mode_uses_dropout(name):
    m = _jitter(build_model(name, output_n=10, **({"num_blocks": 4} if name == "simlpe" else {"num_stage": 2})))
    x = _past(4, m.input_n)
    m.eval()
    with torch.no_grad():
        a, b = m(x), m(x)
    assert torch.equal(a, b)
    # One sample gives the same answer alone and in a batch (no cross-sample coupling in eval).
    with torch.no_grad():
        torch.testing.assert_close(m(x[1:2]), a[1:2], atol=1e-3, rtol=1e-5)
    if name != "simlpe":
        m.train()
        with torch.no_grad():
            assert not torch.equal(m(x), m(x))


@pytest.mark.parametrize("name", ["tim-gcn", "dct-gcn", "simlpe"])
def test_bad_input_is_a_clear_error(name):
    m = build_model(name)
    with pytest.raises(ValueError, match=r"past: expected shape \(B, \d+, 66\)"):
        m(torch.zeros(2, m.input_n + 1, 66))
    with pytest.raises(ValueError, match="past: expected shape"):
        m(torch.zeros(m.input_n, 66))
    with pytest.raises(TypeError, match="floating-point"):
        m(torch.zeros(2, m.input_n, 66, dtype=torch.long))
    with pytest.raises(TypeError, match="torch.Tensor"):
        m(np.zeros((2, m.input_n, 66), np.float32))


def test_build_model_errors():
    with pytest.raises(ValueError, match="unknown model"):
        build_model("lstm")
    with pytest.raises(ValueError, match="bad hyper-parameters"):
        build_model("tim-gcn", hidden=3)
    with pytest.raises(ValueError, match="input_n"):
        build_model("tim-gcn", input_n=0)
    with pytest.raises(ValueError, match="dropout"):
        build_model("dct-gcn", dropout=1.0)


# --------------------------------------------------------------------------- ONNX


def _srnn_inputs(input_n: int, output_n: int) -> np.ndarray:
    from humomo.data import load_h36m, test_windows

    ms = load_h36m(H36M, subjects=["S5"], actions=["walking", "eating", "phoning", "walkingdog"], warn=False)
    ws = test_windows(ms, "srnn", input_n=input_n, output_n=output_n,
                      actions=["walking", "eating", "phoning", "walkingdog"], warn=False)
    return ws.inputs()[:, :, list(H36M_USED_22)].reshape(len(ws), input_n, 66).astype(np.float32)


@needs_h36m
@pytest.mark.parametrize("name,output_n,kw,tol", [
    ("tim-gcn", 10, {}, 1e-4),
    # DCT-GCN works on DCT coefficients of ~6,000 mm (sqrt(35) x positions), whose float32 step is
    # 4.9e-4; through the inverse DCT a one-step difference of torch's and onnxruntime's matmuls
    # is ~1e-4 mm, so two float32 steps (1.2e-4 mm) are allowed here.
    ("dct-gcn", 25, {"num_stage": 2}, 2.5e-4),
    ("simlpe", 25, {}, 1e-4),
])
def test_onnx_export_parity_on_real_windows(tmp_path, name, output_n, kw, tol):
    pytest.importorskip("onnx")
    pytest.importorskip("onnxruntime")
    import onnx
    import onnxruntime as ort

    from humomo.export import export_onnx, onnx_metadata, onnx_parity

    # Weights moved off their initialisation by about what training does (larger random
    # perturbations make siMLPe's 3-pass rollout leave the human range of positions), and
    # BatchNorm running statistics away from (0, 1), as in a trained model.
    # Seeded: the global RNG state at this point used to depend on PYTHONHASHSEED (earlier,
    # hash-ordered use of it), which made the initialisation, and one siMLPe case in 3 reaching two
    # float32 steps (1.2e-4 mm), vary between runs. Seeds 0-9 all give one step (6.1e-5 mm).
    torch.manual_seed(0)
    m = _jitter(build_model(name, output_n=output_n, **kw), scale=0.005).eval()
    g = torch.Generator().manual_seed(2)
    for mod in m.modules():
        if isinstance(mod, torch.nn.BatchNorm1d):
            mod.running_mean.copy_(torch.rand(mod.running_mean.shape, generator=g) - 0.5)
            mod.running_var.copy_(torch.rand(mod.running_var.shape, generator=g) * 1.5 + 0.5)
    path = export_onnx(m, tmp_path / f"{name}.onnx", input_n=m.input_n, output_n=output_n, name=f"test-{name}")
    meta = onnx_metadata(path)
    assert meta["humomo.input_frames"] == str(m.input_n)
    assert meta["humomo.output_frames"] == str(output_n)
    assert meta["humomo.joints"] == "22"
    assert meta["humomo.name"] == f"test-{name}"
    proto = onnx.load(path)
    assert proto.opset_import[0].version == 17
    sess = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    (inp,), (out,) = sess.get_inputs(), sess.get_outputs()
    assert inp.name == "past" and out.name == "future"
    assert inp.shape[1:] == [m.input_n, 66] and isinstance(inp.shape[0], str)  # dynamic batch
    assert out.shape[1:] == [output_n, 66]
    x = _srnn_inputs(m.input_n, output_n)
    # Float32 mm: one float32 step is 6.1e-5 mm below 1024 mm and 1.2e-4 mm above, so 1e-4 mm
    # means "at most one step" for positions under 1 m from the root (all of these windows).
    with torch.no_grad():
        want = predict_future(m, torch.from_numpy(x)).numpy()
    assert np.abs(want).max() < 1024.0
    assert onnx_parity(path, m, x) <= tol
    assert onnx_parity(path, m, x[:1]) <= tol  # batch of one
    assert not m.training


def test_export_argument_errors(tmp_path):
    pytest.importorskip("onnx")
    from humomo.export import export_onnx

    m = build_model("tim-gcn", num_stage=1)
    with pytest.raises(ValueError, match="maps 10 -> 10"):
        export_onnx(m, tmp_path / "a.onnx", input_n=10, output_n=25, name="x")
    with pytest.raises(ValueError, match="joints"):
        export_onnx(m, tmp_path / "a.onnx", input_n=10, output_n=10, joints=25, name="x")
    with pytest.raises(ValueError, match="name"):
        export_onnx(m, tmp_path / "a.onnx", input_n=10, output_n=10, name="")
    with pytest.raises(ValueError, match=".onnx"):
        export_onnx(m, tmp_path / "a.bin", input_n=10, output_n=10, name="x")
    with pytest.raises(TypeError, match="nn.Module"):
        export_onnx(lambda x: x, tmp_path / "a.onnx", input_n=10, output_n=10, name="x")
    assert not list(tmp_path.iterdir())


MODELS_ONNX = Path(__file__).resolve().parents[1] / "python" / "humomo" / "models_onnx"
SHIPPED = sorted(p for p in MODELS_ONNX.glob("*.onnx") if p.with_suffix(".md").exists())
EXPECTED_SHIPPED = {"tim-gcn-h36m-short": ("h36m", 10, 10, 22), "tim-gcn-h36m-long": ("h36m", 10, 25, 22),
                    "tim-gcn-cmu": ("cmu", 10, 25, 25), "simlpe-h36m-short": ("h36m", 50, 10, 22)}


def _card_average(card: str) -> tuple[str, list[float]]:
    """(protocol, average row) of the first score table of a model card."""
    head = card.index("## Scores")
    protocol = card[head:].split("--protocol ")[1].split()[0]
    row = next(ln for ln in card[head:].splitlines() if ln.startswith("| average ("))
    return protocol, [float(v.strip().strip("*")) for v in row.split("|")[2:-1]]


def test_the_shipped_models_are_committed_with_cards():
    assert sorted(p.stem for p in SHIPPED) == sorted(EXPECTED_SHIPPED)
    for p in SHIPPED:
        assert p.stat().st_size <= 20e6, p


@pytest.mark.parametrize("path", SHIPPED, ids=[p.stem for p in SHIPPED])
def test_committed_model_reproduces_its_model_card(path):
    """Each committed model: contract, metadata, and the test-protocol averages of its card
    (rounded to 0.1 mm there), recomputed here through onnxruntime-python (the card was measured
    through the Rust runtime)."""
    ort = pytest.importorskip("onnxruntime")
    from humomo.eval.shortterm import evaluate
    from humomo.export import onnx_metadata

    dataset, t_in, t_out, joints = EXPECTED_SHIPPED[path.stem]
    data = SHARED_DATA / dataset
    if not data.exists():
        pytest.skip(f"shared {dataset} data absent")
    meta = onnx_metadata(path)
    assert (meta["humomo.input_frames"], meta["humomo.output_frames"], meta["humomo.joints"]) == (
        str(t_in), str(t_out), str(joints))
    assert meta["humomo.name"] == path.stem and meta["humomo.dataset"] == dataset
    card = path.with_suffix(".md").read_text()
    protocol, want = _card_average(card)
    assert protocol == ("srnn" if dataset == "h36m" else "cmu")
    sess = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    res = evaluate(lambda p: sess.run(["future"], {"past": p})[0], data, protocol=protocol, input_n=t_in, output_n=t_out)
    got = [res.average[h] for h in res.horizons]
    assert len(got) == len(want)
    np.testing.assert_allclose(got, want, atol=0.051)  # the card's rounding; well inside 1 %


def test_fast_dropout_is_inverted_bernoulli_dropout():
    from humomo.models.gcn import Dropout

    torch.manual_seed(0)
    d = Dropout(0.5)
    x = torch.ones(200_000)
    y = d(x)
    kept = (y != 0).float().mean().item()
    assert abs(kept - 0.5) < 0.005  # Bernoulli(0.5) keep mask (5 sigma ~ 0.0056)
    assert set(torch.unique(y).tolist()) == {0.0, 2.0}  # kept values scaled by 1 / (1 - p)
    assert abs(float(Dropout(0.2)(x).mean()) - 1.0) < 0.005  # unbiased
    d.eval()
    assert torch.equal(d(x), x)
    assert torch.equal(Dropout(0.0).train()(x), x)
    with pytest.raises(ValueError, match="dropout"):
        Dropout(1.0)
