"""Plugin registries: every dataset, labeler, segmenter, feature backbone, model and loss is
registered by name, and a Hydra group of the same name (``conf/<group>/<name>.yaml``) selects it.

A config node for a plugin is ``{name: <registry key>, **kwargs}``; :meth:`Registry.build`
passes the other keys as keyword arguments, so plugins never read a DictConfig themselves.

Registering costs no import: the table at the bottom of this file names each plugin's
``"module:attribute"`` (one :meth:`Registry.lazy` line per plugin), and the module is imported
the first time the name is built or fetched. So ``python -m trav.run --help``, ``--cfg job`` and
a config typo never import torch. The plugin's module still marks its class with
``@DATASETS.register("name")`` (which must agree with the table; a test imports every entry).

To add a plugin: write the class with ``@<REGISTRY>.register("name")`` above it, add
``<REGISTRY>.lazy("name", "trav.pkg.module:Class")`` to the table below, and
``conf/<group>/name.yaml`` starting with ``name: name``.
"""

from __future__ import annotations

import difflib
import importlib
import inspect
from collections.abc import Callable, Mapping
from typing import Any, Generic, TypeVar

from trav.errors import ConfigError, TravError

T = TypeVar("T")


class RegistryError(TravError):
    """The registry table and a plugin's module disagree (a developer error, one line)."""


def closest(word: str, options, n: int = 1) -> str:
    """`` (did you mean X?)`` for the closest of ``options`` to ``word``, or ``""``."""
    hits = difflib.get_close_matches(word, list(options), n=n, cutoff=0.5)
    return f" (did you mean {' or '.join(hits)}?)" if hits else ""


class Registry(Generic[T]):
    """A name -> class (or factory) table for one kind of plugin.

    Entries are either loaded (the object itself, from ``@register``) or lazy
    (``"module:attribute"``, from :meth:`lazy`, imported by :meth:`get` on first use).
    """

    def __init__(self, kind: str):
        self.kind = kind
        self._table: dict[str, Callable[..., T]] = {}
        self._lazy: dict[str, str] = {}

    def lazy(self, name: str, target: str) -> None:
        """Register ``name`` as ``"package.module:Attribute"`` without importing the module."""
        module, sep, attr = target.partition(":")
        if not sep or not module or not attr:
            raise RegistryError(f"{self.kind} {name!r}: lazy target {target!r} must be 'package.module:Attribute'")
        if name in self._lazy or name in self._table:
            raise RegistryError(f"{self.kind} {name!r} is registered twice ({self._where(name)} and {target})")
        self._lazy[name] = target

    def _where(self, name: str) -> str:
        if name in self._lazy:
            return self._lazy[name]
        obj = self._table[name]
        return f"{obj.__module__}:{getattr(obj, '__qualname__', obj)}"

    def register(self, name: str) -> Callable[[Callable[..., T]], Callable[..., T]]:
        """Decorator: ``@LABELERS.register("ours")`` above a class or factory function."""

        def deco(obj: Callable[..., T]) -> Callable[..., T]:
            if name in self._table:
                raise KeyError(
                    f"{self.kind} {name!r} is registered twice "
                    f"({self._table[name].__module__} and {obj.__module__})"
                )
            target = self._lazy.get(name)
            if target is not None and target.partition(":")[0] != obj.__module__:
                raise RegistryError(
                    f"{self.kind} {name!r} is registered in {obj.__module__} but trav/registry.py points "
                    f"it at {target}; fix the {self.kind} table there"
                )
            self._table[name] = obj
            obj.registry_name = name  # type: ignore[attr-defined]
            return obj

        return deco

    def get(self, name: str) -> Callable[..., T]:
        """The class or factory registered as ``name``, importing its module on first use."""
        if name in self._table:
            return self._table[name]
        if name not in self._lazy:
            valid = ", ".join(self.names()) or "(none registered)"
            raise KeyError(f"unknown {self.kind} {name!r}{closest(name, self.names())}; valid names: {valid}")
        target = self._lazy[name]
        module_name, _, attr = target.partition(":")
        module = importlib.import_module(module_name)
        obj = getattr(module, attr, None)
        if obj is None:
            raise RegistryError(
                f"{self.kind} {name!r}: trav/registry.py points it at {target}, but {module_name} defines "
                f"no {attr!r}; fix the {self.kind} table in trav/registry.py"
            )
        loaded = self._table.get(name)
        if loaded is not None and loaded is not obj:
            raise RegistryError(
                f"{self.kind} {name!r}: {module_name} registers {loaded.__qualname__} but trav/registry.py "
                f"points at {attr}; make them agree"
            )
        if loaded is None:  # a plugin without the decorator: the table alone registers it
            self._table[name] = obj
            try:
                obj.registry_name = name  # type: ignore[attr-defined]
            except (AttributeError, TypeError):
                pass
        return obj

    def build(self, cfg: Mapping[str, Any] | Any, **extra: Any) -> T:
        """Instantiate from a config node ``{name: ..., **kwargs}``; ``extra`` kwargs win.

        A key the plugin does not take is a :class:`~trav.errors.ConfigError` naming the
        closest key it does take (Hydra's ``+group.key=...`` would otherwise add it silently).
        """
        from omegaconf import DictConfig, OmegaConf

        if isinstance(cfg, DictConfig):
            cfg = OmegaConf.to_container(cfg, resolve=True)
        cfg = dict(cfg)
        if "name" not in cfg:
            raise KeyError(f"a {self.kind} config needs a 'name' key; got keys {sorted(cfg)}")
        name = cfg.pop("name")
        cfg.update(extra)
        factory = self.get(name)
        _check_kwargs(self.kind, name, factory, cfg)
        return factory(**cfg)

    def load_all(self) -> None:
        """Import every lazily registered module (tests: every entry resolves)."""
        for name in self.names():
            self.get(name)

    def names(self) -> list[str]:
        return sorted(set(self._table) | set(self._lazy))

    def __contains__(self, name: str) -> bool:
        return name in self._table or name in self._lazy

    def __repr__(self) -> str:
        return f"Registry({self.kind!r}, {self.names()})"


def _check_kwargs(kind: str, name: str, factory: Callable, kwargs: Mapping[str, Any]) -> None:
    try:
        params = inspect.signature(factory).parameters
    except (TypeError, ValueError):  # builtins without a signature: let the call decide
        return
    if any(p.kind is p.VAR_KEYWORD for p in params.values()):
        return
    takes = [k for k, p in params.items() if p.kind in (p.KEYWORD_ONLY, p.POSITIONAL_OR_KEYWORD)]
    for key in kwargs:
        if key not in takes:
            raise ConfigError(
                f"{kind}.{key}: {kind} {name!r} has no setting {key!r}{closest(key, takes)}; "
                f"its settings: {', '.join(takes)}"
            )


DATASETS: Registry = Registry("dataset")
LABELERS: Registry = Registry("labeler")
SEGMENTERS: Registry = Registry("segmenter")
FEATURES: Registry = Registry("features")
MODELS: Registry = Registry("model")
LOSSES: Registry = Registry("loss")

#: Hydra group name -> registry; the config/registry consistency test walks this table.
REGISTRIES: dict[str, Registry] = {
    "dataset": DATASETS,
    "labeler": LABELERS,
    "segmenter": SEGMENTERS,
    "features": FEATURES,
    "model": MODELS,
    "loss": LOSSES,
}

# ---- the plugin table: one line per plugin, imported on first use ---------------------------
DATASETS.lazy("folder", "trav.datasets.folder:FolderDataset")
DATASETS.lazy("kitti360", "trav.datasets.kitti360:Kitti360Dataset")
DATASETS.lazy("rellis", "trav.datasets.rellis:RellisDataset")
DATASETS.lazy("synthetic", "trav.datasets.synthetic.adapter:SyntheticDataset")
DATASETS.lazy("synthetic_hard", "trav.datasets.synthetic.adapter:SyntheticHardDataset")

LABELERS.lazy("evaa", "trav.labelers.evaa:EvaaLabeler")
LABELERS.lazy("footprint", "trav.labelers.footprint:FootprintLabeler")
LABELERS.lazy("ours", "trav.labelers.ours:OursLabeler")
LABELERS.lazy("ralcf", "trav.labelers.ralcf:RalcfLabeler")

SEGMENTERS.lazy("opencv", "trav.vision.weightfree:OpenCVSegmenter")
SEGMENTERS.lazy("oracle", "trav.vision.oracle:OracleSegmenter")
SEGMENTERS.lazy("sam", "trav.vision.sam:SamSegmenter")

FEATURES.lazy("dinov2", "trav.vision.features:DinoV2Features")
FEATURES.lazy("effnet_lite0", "trav.vision.features:EffNetLite0Features")

MODELS.lazy("dual_stream", "trav.models.nets:DualStreamNet")
MODELS.lazy("ftfoot", "trav.models.baselines:FtFootNet")
MODELS.lazy("image_only", "trav.models.nets:ImageOnlyNet")
MODELS.lazy("vstrong", "trav.models.baselines:VStrongNet")

LOSSES.lazy("evaa", "trav.losses.baselines:EvaaLoss")
LOSSES.lazy("ftfoot", "trav.losses.baselines:FtFootLoss")
LOSSES.lazy("lovasz_dense", "trav.losses.refined:LovaszDenseLoss")
LOSSES.lazy("refined", "trav.losses.refined:RefinedLoss")
LOSSES.lazy("vstrong", "trav.losses.baselines:VStrongLoss")
