"""Every number the paper gives, as the composed config (and the code's defaults) hold it.

Each assertion quotes the sentence of the paper (Fang et al., ``seed-paper.tex``, Sec. III and
IV-C "Implementation Details") it comes from. The numbers are written here by hand, not read
from conf/: a changed default has to change this file too, on purpose.
"""

from __future__ import annotations

import inspect

import pytest
from hydra import compose, initialize_config_dir

from trav.run import CONF_DIR


def _cfg(*overrides: str):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose(config_name="config", overrides=list(overrides))


def _defaults(cls) -> dict:
    return {k: p.default for k, p in inspect.signature(cls.__init__).parameters.items()
            if p.default is not inspect.Parameter.empty}


@pytest.fixture(scope="module")
def cfg():
    return _cfg()


def test_labeling_constants_shared_by_all_datasets(cfg):
    lab = cfg.labeler
    assert lab.name == "ours"
    # "The area scaling factor $\lambda_a$ is fixed at 0.8."
    assert lab.lambda_a == 0.8
    # "$\tau$ is set to 80 to filter out outliers."
    assert lab.tau == 80
    # "$\tau_{\mathrm{pos}}$ and $\tau_{\mathrm{neg}}$ are assigned values of 0.9 and 0.1,
    # respectively."
    assert (lab.tau_pos, lab.tau_neg) == (0.9, 0.1)
    # "The dilated kernel radius is set to 100 to encompass ambiguous regions while avoiding
    # ineffective prompts." The radius is in pixels of RELLIS-3D's 1920 x 1200 images
    # (Sec. IV-A), the resolution the paper tuned it on; trav scales it by W / 1920.
    assert lab.dilation_radius_px == 100 and lab.reference_width == 1920
    # "our retrieval strategy is to select the candidate that yields the lowest average
    # activation score over the negative points"; "SAM ... three candidate masks"
    assert lab.retrieval == "lowest_negative_activation" and lab.multimask is True
    assert lab.refined_prompts is True


def test_labeler_code_defaults_are_the_papers():
    """A labeler built without a config (a library user) gets the paper's numbers too."""
    from trav.labelers.ours import OursLabeler

    d = _defaults(OursLabeler)
    assert (d["lambda_a"], d["tau"], d["tau_pos"], d["tau_neg"]) == (0.8, 80.0, 0.9, 0.1)
    assert (d["dilation_radius_px"], d["reference_width"]) == (100.0, 1920)
    # RELLIS-3D's set is the code default (see the per-dataset test below)
    assert (d["c_step"], d["c_slope"], d["w_step"], d["w_slope"], d["num_prompts"]) == (0.1, 0.15, 0.5, 0.5, 25)


RELLIS = {"c_step": 0.1, "c_slope": 0.15, "w_step": 0.5, "w_slope": 0.5, "num_prompts": 25}
# "In KITTI-360 and Campus dataset, we only consider the step attribute to detect low
# obstacles, setting $c_{\mathrm{step}}$ as 0.05, and sample 10 positive and negative prompts."
# (step only: w_slope = 0; T_geo is normalised by w_step + w_slope, so w_step = 1)
STEP_ONLY = {"c_step": 0.05, "w_step": 1.0, "w_slope": 0.0, "num_prompts": 10}


@pytest.mark.parametrize("overrides,expected", [
    # "in RELLIS-3D, due to the uneven terrain, we set $c_{\mathrm{step}}$ as 0.1 and
    # $c_{\mathrm{slope}}$ as 0.15, with corresponding weights $w_{\mathrm{step}}$ and
    # $w_{\mathrm{slope}}$ both assigned 0.5. Given the high image resolution and complex scene,
    # we sample 25 positive and negative prompts to cover more area."
    (["dataset=rellis"], RELLIS),
    (["dataset=kitti360"], STEP_ONLY),
    (["dataset=folder"], STEP_ONLY),                               # a robot's own drive: campus set
    (["dataset=synthetic", "dataset.kind=offroad"], RELLIS),       # off-road world: RELLIS set
    (["dataset=synthetic", "dataset.kind=urban"], STEP_ONLY),      # urban world: KITTI-360 set
    (["dataset=synthetic", "dataset.kind=campus"], STEP_ONLY),
], ids=["rellis", "kitti360", "folder", "synthetic-offroad", "synthetic-urban", "synthetic-campus"])
def test_per_dataset_labeling_constants(overrides, expected):
    lab = _cfg(*overrides).labeler
    for key, value in expected.items():
        assert lab[key] == value, key
    # the same K reaches the EVAA baseline's prompts (the baselines are compared at equal K)
    assert _cfg(*overrides, "labeler=evaa").labeler.num_prompts == expected["num_prompts"]


def test_evaa_horizon():
    # "EVAA, a SAM-based approach that utilizes future footstep locations over a three-second
    # horizon as prompts"
    assert _cfg("labeler=evaa").labeler.horizon_s == 3.0


def test_refined_loss_weight(cfg):
    from trav.losses.refined import RefinedLoss

    # "The weight of the auxiliary loss is empirically set to $\lambda_s = 0.4$ following
    # [SNE-RoadSegV2]." (L = Lovasz(y_hat, y_SAM-masked) + lambda_s CE(y_hat, y_LiDAR-sparse))
    assert cfg.loss.name == "refined" and cfg.loss.lambda_s == 0.4
    assert _defaults(RefinedLoss)["lambda_s"] == 0.4
    # the ablation w/o refined loss drops the masked CE term entirely
    assert _cfg("ablation=wo_refined_loss").loss.name == "lovasz_dense"


def test_training_schedule(cfg):
    from trav.models.module import warmup_cosine

    # "We train for 10 epochs with an initial learning rate of 0.001. After a warm-up in the
    # first epoch, the learning rate decays via a cosine schedule."
    assert cfg.trainer.max_epochs == 10
    assert cfg.train.lr == 1e-3
    assert cfg.train.warmup_epochs == 1
    # the schedule's shape: linear up to the full rate over the warm-up, then a cosine
    # (half-way through the decay the factor is the mean of 1 and the final factor)
    f = [warmup_cosine(s, warmup_steps=10, total_steps=110, min_factor=0.0) for s in range(110)]
    assert f[9] == pytest.approx(1.0) and f[0] == pytest.approx(0.1)
    assert f[10] == pytest.approx(1.0) and f[60] == pytest.approx(0.5, abs=1e-9)
    assert all(a >= b for a, b in zip(f[10:], f[11:], strict=False))


def test_network_is_the_papers_two_stream_design(cfg):
    # "we employ a dual-stream network where semantic and geometric features are extracted
    # independently in the encoder and fused in the decoder" ... "the LiDAR encoder adopts a
    # SalsaNext architecture modified with sparse convolutions"
    assert cfg.model.name == "dual_stream" and cfg.model.lidar_encoder.in_channels == 5
