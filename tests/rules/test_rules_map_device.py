"""Every tensor the map makes is made on the map's device (``trav/deploy/mapping.py``).

On a CUDA map a tensor made on the CPU beside the layers is an error ("Expected all tensors to
be on the same device") or a silent host round trip, but on a CPU-only machine (this CI) the
CPU is the map's device too, so no result can tell a ``device=`` left out from one given.
Instead, a :class:`~torch.overrides.TorchFunctionMode` watches the tensors that mapping.py's
own lines create (``torch.zeros``, ``full``, ``arange``, ``tensor``, ``as_tensor`` and
``Tensor.to``) while a map is built, updated from numpy and from torch scans, and read with
each baseline rule, and records each call that does not name the map's device.
"""

from __future__ import annotations

import sys

import numpy as np
import pytest
import torch
from torch.overrides import TorchFunctionMode

import trav.deploy.mapping as mapping
from trav.deploy.mapping import TraversabilityMap

FACTORIES = {torch.zeros, torch.full, torch.arange, torch.tensor, torch.as_tensor, torch.empty,
             torch.ones, torch.linspace}


class DeviceAudit(TorchFunctionMode):
    """Records ``(function, line, device)`` for each tensor a line of mapping.py makes without
    naming ``device`` (a factory's ``device=``, ``Tensor.to``'s first argument or ``device=``)."""

    def __init__(self, device: torch.device):
        super().__init__()
        self.device, self.calls, self.wrong = device, 0, []

    def __torch_function__(self, func, types, args=(), kwargs=None):
        kwargs = kwargs or {}
        caller = sys._getframe(1)
        if caller.f_code.co_filename == mapping.__file__:
            if func in FACTORIES:
                dev = kwargs.get("device")
            elif func is torch.Tensor.to:
                dev = kwargs.get("device", args[1] if len(args) > 1 else None)
            else:
                dev = self.device
            if func in FACTORIES or func is torch.Tensor.to:
                self.calls += 1
                if dev is None or torch.device(dev) != self.device:
                    self.wrong.append((func.__name__, caller.f_lineno, dev))
        return func(*args, **kwargs)


def flat_scan(n: int = 4000, seed: int = 0) -> np.ndarray:
    """(n, 4) float32 points of flat ground 1 m below the LiDAR, within 1.8 m of it."""
    rng = np.random.default_rng(seed)
    xy = rng.uniform(-1.8, 1.8, (n, 2))
    return np.c_[xy, np.full(n, -1.0) + 0.01 * rng.standard_normal(n), np.ones(n)].astype(np.float32)


def lidar_pose() -> np.ndarray:
    T = np.eye(4)
    T[2, 3] = 1.0
    return T


@pytest.mark.parametrize("baseline", ["ring", "footprint"])
def test_every_tensor_the_map_makes_names_its_device(baseline):
    dev = torch.device("cpu")
    with DeviceAudit(dev) as audit:
        m = TraversabilityMap(size=4.0, resolution=0.1, device=dev, baseline=baseline,
                              min_baseline_cells=1, ring_radius=1.5, ring_height=1.0,
                              footprint_radius=1.0, min_range=0.1)
        scan = flat_scan()
        m.update_points(scan, lidar_pose(), np.full(len(scan), 0.8, np.float32))  # numpy scan
        m.update_points(torch.from_numpy(flat_scan(seed=1)), lidar_pose(),
                        torch.full((4000,), 0.7))  # torch scan and probabilities
        layers = m.layers()
    assert m.baseline_source == baseline  # the rule whose quantile line ran
    assert np.isfinite(layers["trav"]).any() and np.isfinite(layers["geo_trav"]).any()
    assert audit.calls >= 10 and audit.wrong == []


def test_the_audit_names_a_tensor_made_without_the_device():
    # the check itself: lines compiled as mapping.py's that make tensors on the default device
    dev = torch.device("cpu")
    code = compile("import torch\n"
                   "a = torch.zeros(2)\n"
                   "b = torch.ones(2).to(dtype=torch.float64)\n"
                   "c = torch.full((2,), 1.0, device=None)\n"
                   "d = torch.tensor(0.5, device=dev).to(dev)\n", mapping.__file__, "exec")
    with DeviceAudit(dev) as audit:
        torch.zeros(3)  # made by this file's line: not audited
        exec(code, {"dev": dev})
    assert audit.wrong == [("zeros", 2, None), ("ones", 3, None), ("to", 3, None), ("full", 4, None)]
    assert audit.calls == 6
