"""How a checkpoint file is opened (``trav/deploy/checkpoint.py``'s ``_read``, reached by
``predict``, ``map``, ``export`` and ``checkpoint_threshold``): never by unpickling code (a
checkpoint that holds a pickled object is refused, not run), the refusal naming the
exception's type and its first line, and a dictionary without a ``state_dict`` refused
even when its hyper-parameters look like trav's.
"""

from __future__ import annotations

import pytest
import torch

from trav.deploy.checkpoint import CheckpointError, checkpoint_threshold

RAN = []


class Payload:
    """What a hostile checkpoint could hold: unpickling it calls ``RAN.append``."""

    def __reduce__(self):
        return (RAN.append, ("unpickled",))


def refusal(path) -> str:
    with pytest.raises(CheckpointError) as e:
        checkpoint_threshold(path)
    return str(e.value)


def test_a_checkpoint_holding_a_pickled_object_is_refused_and_its_code_never_runs(tmp_path):
    p = tmp_path / "evil.ckpt"
    torch.save({"state_dict": {}, "hyper_parameters": {"model_cfg": {}}, "x": Payload()}, p)
    RAN.clear()
    msg = refusal(p)
    assert RAN == []
    assert msg.startswith(f"{p}: not a trav checkpoint (UnpicklingError: Weights only load failed.")
    assert msg.endswith("); pass a file written by stages=[train]")


def test_the_refusal_names_the_exceptions_type_and_first_line(tmp_path):
    p = tmp_path / "text.ckpt"
    p.write_text("not a zip file\nsecond line\n")
    try:
        torch.load(str(p), map_location="cpu", weights_only=True)
    except Exception as e:  # noqa: BLE001 - what torch raises for it, in its words
        want = f"{type(e).__name__}: {str(e).splitlines()[0][:160]}"
    assert refusal(p) == f"{p}: not a trav checkpoint ({want}); pass a file written by stages=[train]"


def test_a_dictionary_without_a_state_dict_is_refused(tmp_path):
    p = tmp_path / "no_state.ckpt"
    torch.save({"hyper_parameters": {"model_cfg": {"name": "ours"}}}, p)
    assert refusal(p) == (f"{p}: not a trav checkpoint (no state_dict with model_cfg hyper-parameters); "
                          "pass a file written by stages=[train]")


def test_a_model_config_this_version_cannot_build_is_named(tmp_path):
    from trav.deploy.checkpoint import build_network, load_network

    cfg = {"name": "no_such_net", "image_size": [64, 48]}
    try:
        build_network(cfg)
    except (KeyError, TypeError, ValueError) as e:
        first = (str(e).splitlines() or [""])[0][:160]
    p = tmp_path / "other.ckpt"
    torch.save({"state_dict": {}, "hyper_parameters": {"model_cfg": cfg}}, p)
    with pytest.raises(CheckpointError) as e:
        load_network(p)
    assert str(e.value) == (f"{p}: its model config 'no_such_net' is not one this trav version builds "
                            f"({first}); use the trav version that trained it or retrain")
    assert first  # the registry's own words are in it


@pytest.fixture(scope="module")
def tiny_ckpt(tmp_path_factory):
    from tests.test_module import tiny_cfg
    from tests.test_predictor import NET, save_ckpt
    from trav.models.module import TravLightningModule

    module = TravLightningModule(tiny_cfg("dual_stream"), {"name": "refined"}, image_size=NET)
    return save_ckpt(module, tmp_path_factory.mktemp("ck") / "last.ckpt")


def test_a_loaded_network_carries_its_config_threshold_and_path(tiny_ckpt):
    from trav.deploy.checkpoint import load_network, store_eval_threshold

    ck = torch.load(str(tiny_ckpt), weights_only=True)
    store_eval_threshold(tiny_ckpt, 0.42, f1=0.9, split="val")
    net = load_network(tiny_ckpt)
    assert net.path == tiny_ckpt and net.threshold == pytest.approx(0.42)
    assert net.model_cfg["name"] == ck["hyper_parameters"]["model_cfg"]["name"] == "dual_stream"
    assert net.image_size == tuple(ck["hyper_parameters"]["image_size"]) and not net.model.training


def test_weights_of_another_shape_and_no_image_size_are_named(tiny_ckpt, tmp_path):
    from trav.deploy.checkpoint import load_network

    ck = torch.load(str(tiny_ckpt), weights_only=True)
    key = next(k for k in ck["state_dict"] if k.startswith("model.") and ck["state_dict"][k].ndim == 4)
    bad = dict(ck, state_dict={**ck["state_dict"], key: torch.zeros(1, 1, 1, 1)})
    p = tmp_path / "bad.ckpt"
    torch.save(bad, p)
    with pytest.raises(CheckpointError) as e:
        load_network(p)
    msg = str(e.value)
    assert msg.startswith(f"{p}: weights do not fit model 'dual_stream' of this trav version (")
    assert msg.endswith("); use the trav version that trained it or retrain")
    unsized = dict(ck, hyper_parameters={**ck["hyper_parameters"], "image_size": None})
    p = tmp_path / "unsized.ckpt"
    torch.save(unsized, p)
    with pytest.raises(CheckpointError) as e:
        load_network(p)
    assert str(e.value) == (f"{p}: records no training image size and has no run config.yaml beside it; "
                            "pass image_size=(W, H) (the run's train.image_size)")


def test_a_loaded_network_takes_its_threshold_from_the_eval_sidecar(tiny_ckpt, tmp_path):
    import json
    import shutil

    from trav.deploy.checkpoint import load_network

    p = tmp_path / "ro.ckpt"
    shutil.copy(tiny_ckpt, p)
    ck = torch.load(str(p), weights_only=True)
    ck.pop("trav_eval", None)
    torch.save(ck, p)
    (tmp_path / "ro.ckpt.eval.json").write_text(json.dumps({"threshold": 0.37, "f1": 0.8, "split": "val"}))
    assert load_network(p).threshold == pytest.approx(0.37)


def test_the_weight_error_quotes_the_line_that_names_the_tensor(tiny_ckpt, tmp_path):
    from trav.deploy.checkpoint import load_network

    ck = torch.load(str(tiny_ckpt), weights_only=True)
    key = next(k for k in ck["state_dict"] if k.startswith("model.") and ck["state_dict"][k].ndim == 4)
    p = tmp_path / "bad.ckpt"
    torch.save(dict(ck, state_dict={**ck["state_dict"], key: torch.zeros(1, 1, 1, 1)}), p)
    with pytest.raises(CheckpointError) as e:
        load_network(p)
    assert f"(size mismatch for {key[len('model.'):]}: copying a param with shape" in str(e.value)


def test_the_quoted_weight_error_is_cut_at_160_characters(tiny_ckpt, tmp_path):
    from trav.deploy.checkpoint import load_network

    ck = torch.load(str(tiny_ckpt), weights_only=True)
    key = next(k for k in ck["state_dict"] if k.startswith("model.") and ck["state_dict"][k].ndim == 4)
    p = tmp_path / "bad.ckpt"
    state = {**ck["state_dict"], key: torch.zeros(1, 1, 1, 1)}
    torch.save(dict(ck, state_dict=state), p)
    # torch's own words for the same state: the line that names the tensor
    model = load_network(tiny_ckpt).model
    with pytest.raises(RuntimeError) as torch_err:
        model.load_state_dict({k[len("model."):]: v for k, v in state.items() if k.startswith("model.")})
    line = str(torch_err.value).splitlines()[1].strip()
    assert len(line) > 160  # the case is one the cut shortens
    with pytest.raises(CheckpointError) as e:
        load_network(p)
    assert str(e.value) == (f"{p}: weights do not fit model 'dual_stream' of this trav version "
                            f"({line[:160]}); use the trav version that trained it or retrain")


def test_a_missing_or_an_extra_weight_is_refused(tiny_ckpt, tmp_path):
    from trav.deploy.checkpoint import load_network

    ck = torch.load(str(tiny_ckpt), weights_only=True)
    key = next(k for k in ck["state_dict"] if k.startswith("model."))
    missing = {k: v for k, v in ck["state_dict"].items() if k != key}
    extra = {**ck["state_dict"], "model.not_a_layer.weight": torch.zeros(1)}
    for name, state in (("missing", missing), ("extra", extra)):
        p = tmp_path / f"{name}.ckpt"
        torch.save(dict(ck, state_dict=state), p)
        with pytest.raises(CheckpointError, match=r"weights do not fit model 'dual_stream'"):
            load_network(p)


def test_a_checkpoint_written_on_a_gpu_loads_on_the_cpu(tiny_ckpt, tmp_path, monkeypatch):
    # train on a GPU machine, deploy on a CPU one: the file's storages say "cuda:0" (written here
    # by tagging them so, as torch.save does for CUDA tensors); torch.load would try to put them
    # there ("Attempting to deserialize object on a CUDA device") without map_location="cpu"
    from trav.deploy.checkpoint import _read, load_network

    ck = torch.load(str(tiny_ckpt), weights_only=True)
    p = tmp_path / "gpu.ckpt"
    with monkeypatch.context() as mp:
        mp.setattr(torch.serialization, "location_tag", lambda storage: "cuda:0")
        torch.save(ck, p)
    assert b"cuda:0" in p.read_bytes()
    assert {v.device.type for v in _read(p)["state_dict"].values()} == {"cpu"}
    net = load_network(p)
    assert {q.device.type for q in net.model.parameters()} == {"cpu"}
