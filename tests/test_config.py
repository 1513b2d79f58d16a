"""Config groups and registries stay equal, and every registered plugin builds from its file."""

from pathlib import Path

import pytest
import yaml
from hydra import compose, initialize_config_dir

import trav  # noqa: F401  (registers everything)
from trav.registry import REGISTRIES
from trav.run import CONF_DIR
from trav.stages.context import build_dataset


@pytest.mark.parametrize("group", sorted(REGISTRIES))
def test_group_files_equal_registry_names(group: str):
    files = sorted(p.stem for p in (CONF_DIR / group).glob("*.yaml"))
    assert files == REGISTRIES[group].names(), (
        f"conf/{group}/ and the {group} registry differ: each plugin needs one lazy(...) line in "
        "trav/registry.py's table and one conf file")
    for stem in files:
        node = yaml.safe_load((CONF_DIR / group / f"{stem}.yaml").read_text())
        assert node.get("name") == stem, f"conf/{group}/{stem}.yaml must start with name: {stem}"


def test_config_groups_exist():
    root = yaml.safe_load((CONF_DIR / "config.yaml").read_text())
    groups = {next(iter(d)) for d in root["defaults"] if isinstance(d, dict)}
    for g in [*REGISTRIES, "trainer", "logger", "paths", "experiment", "ablation", "table"]:
        assert g in groups, f"conf/config.yaml defaults lack the {g} group"
        assert (CONF_DIR / g).is_dir()


def _compose(overrides):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose(config_name="config", overrides=overrides)


def dataset_overrides(name: str, tmp_path: Path) -> list[str]:
    """Overrides that point each dataset's conf file at small data the test writes."""
    if name == "folder":
        from tests.conftest import write_folder_drive

        return [f"dataset.root={write_folder_drive(tmp_path / 'f')}"]
    if name in ("synthetic", "synthetic_hard"):
        from tests.synthetic_tiny import TINY_OVERRIDES

        return [f"dataset.root={tmp_path / 'syn'}", *TINY_OVERRIDES]
    if name == "rellis":
        from tests.test_dataset_rellis import write_rellis_fixture

        root = write_rellis_fixture(tmp_path / "rellis")
        return [f"dataset.root={root}", "dataset.sequences=[00000]"]
    if name == "kitti360":
        from tests.test_dataset_kitti360 import write_kitti360_fixture

        root, drive = write_kitti360_fixture(tmp_path / "kitti")
        return [f"dataset.root={root}", f"dataset.sequences=[{drive}]"]
    raise AssertionError(f"no test data for dataset {name!r}: add it here")


@pytest.mark.parametrize("name", REGISTRIES["dataset"].names())
def test_every_dataset_builds_from_its_conf(name: str, tmp_path: Path):
    cfg = _compose([f"dataset={name}", *dataset_overrides(name, tmp_path)])
    ds = build_dataset(cfg.dataset)
    (seq, *_) = ds.sequences("all")
    frame = seq[0]
    assert frame.image.ndim == 3 and frame.points.shape[1] == 4


# options that need a downloaded weights file: without it, building must fail with the
# one-line error naming the file and its config key (the real loaders are tested on tiny
# models in tests/test_vision_*.py)
NEEDS_WEIGHTS = {("segmenter", "sam"): "segmenter.checkpoint", ("features", "dinov2"): "features.weights"}


@pytest.mark.parametrize("group,name", [(g, n) for g in ("segmenter", "features", "model", "loss")
                                        for n in REGISTRIES[g].names()])
def test_every_backend_model_and_loss_builds_from_its_conf(group: str, name: str, tmp_path: Path):
    from trav.vision.weights import MissingWeightsError

    cfg = _compose([f"{group}={name}", f"paths.weights_dir={tmp_path}"])
    if (group, name) in NEEDS_WEIGHTS:
        with pytest.raises(MissingWeightsError, match=NEEDS_WEIGHTS[group, name].replace(".", r"\.")) as e:
            REGISTRIES[group].build(cfg[group])
        assert "\n" not in str(e.value) and str(tmp_path) in str(e.value)
    else:
        assert REGISTRIES[group].build(cfg[group]) is not None


@pytest.mark.parametrize("name", REGISTRIES["labeler"].names())
def test_every_labeler_builds_from_its_conf(name: str, tmp_path: Path):
    from trav.stages.context import RunContext
    from trav.stages.label import build_labeler

    cfg = _compose([f"labeler={name}", "segmenter=opencv", "features=effnet_lite0"])
    labeler = build_labeler(RunContext(cfg=cfg, out_dir=tmp_path))
    assert labeler.registry_name == name
