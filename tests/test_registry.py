import pytest

from trav.registry import Registry, RegistryError


def test_register_get_build_names():
    reg = Registry("thing")

    @reg.register("a")
    class A:
        def __init__(self, *, x, y=2):
            self.x, self.y = x, y

    assert reg.names() == ["a"]
    assert reg.get("a") is A
    obj = reg.build({"name": "a", "x": 1}, y=5)
    assert (obj.x, obj.y) == (1, 5)
    assert "a" in reg and A.registry_name == "a"


def test_duplicate_and_unknown_raise():
    reg = Registry("thing")
    reg.register("a")(lambda: None)
    with pytest.raises(KeyError, match="registered twice"):
        reg.register("a")(lambda: None)
    with pytest.raises(KeyError, match=r"unknown thing 'b'; valid names: a"):
        reg.get("b")
    with pytest.raises(KeyError, match="needs a 'name' key"):
        reg.build({"x": 1})


def test_build_accepts_dictconfig():
    from omegaconf import OmegaConf

    reg = Registry("thing")
    reg.register("f")(lambda *, v: v * 2)
    assert reg.build(OmegaConf.create({"name": "f", "v": 3})) == 6


def test_lazy_entry_imports_on_get_and_lists_without_import(tmp_path, monkeypatch):
    import sys

    pkg = tmp_path / "lazy_plugins_pkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "good.py").write_text("class Good:\n    def __init__(self, *, v=1):\n        self.v = v\n")
    (pkg / "empty.py").write_text("x = 1\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    reg = Registry("thing")
    reg.lazy("good", "lazy_plugins_pkg.good:Good")
    reg.lazy("gone", "lazy_plugins_pkg.empty:Gone")
    assert reg.names() == ["gone", "good"] and "good" in reg
    assert "lazy_plugins_pkg.good" not in sys.modules  # listing names imports nothing
    assert reg.build({"name": "good", "v": 3}).v == 3 and reg.get("good").registry_name == "good"
    with pytest.raises(RegistryError, match=r"points it at lazy_plugins_pkg\.empty:Gone, but lazy_plugins_pkg\.empty defines no 'Gone'"):
        reg.get("gone")
    with pytest.raises(KeyError, match=r"unknown thing 'god' \(did you mean good\?\)"):
        reg.get("god")
    with pytest.raises(RegistryError, match="registered twice"):
        reg.lazy("good", "x.y:Z")
    with pytest.raises(RegistryError, match="must be 'package.module:Attribute'"):
        reg.lazy("bad", "no_colon")


def test_decorator_must_agree_with_the_table():
    reg = Registry("thing")
    reg.lazy("a", "somewhere.else:A")
    with pytest.raises(RegistryError, match="points it at somewhere.else:A"):
        reg.register("a")(type("A", (), {"__module__": "here"}))


def test_unknown_setting_names_the_closest():
    from trav.errors import ConfigError

    reg = Registry("thing")
    reg.register("a")(type("A", (), {"__init__": lambda self, *, radius=1, height=2: None}))
    with pytest.raises(ConfigError, match=r"thing\.radiu: thing 'a' has no setting 'radiu' \(did you mean radius\?\)"):
        reg.build({"name": "a", "radiu": 3})


def test_every_table_entry_resolves_to_its_decorated_plugin():
    """Each lazy entry imports and names the class its module registers, and no module
    registers a plugin the table lacks (add a DATASETS.lazy(...) line in trav/registry.py)."""
    from trav.registry import REGISTRIES

    for group, reg in REGISTRIES.items():
        lazy = set(reg._lazy)
        reg.load_all()
        assert set(reg._table) == lazy, f"{group}: registered but not in trav/registry.py's table: {set(reg._table) - lazy}"
        for name in reg.names():
            assert reg.get(name).registry_name == name
