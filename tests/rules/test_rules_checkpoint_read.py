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
