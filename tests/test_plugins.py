"""Controllers registered by name by other packages (entry-point group ``hydrosim.controllers``).

Each test installs a tiny distribution on disk: a package directory and its ``<name>-<version>.dist-info``
(METADATA, entry_points.txt) on sys.path, as pip would leave it, so that importlib.metadata finds it.
"""

from __future__ import annotations

import importlib
import sys
import textwrap
import warnings
from importlib import metadata

import numpy as np
import pytest

import controllers
import hydrosim
from hydrosim.cli import main
from hydrosim.core.scenario import from_dict
from hydrosim.errors import InputError
from hydrosim.outputs.rundir import read_parquet

LAWS = '''
from dataclasses import dataclass

from controllers.base import Controller


@dataclass(frozen=True)
class SpringGains:
    k: float = 50.0


class Spring(Controller):
    name = "spring"
    Gains = SpringGains
    signal_names = ("spring_torque", "spring_error")

    def __init__(self, gains, dt):
        super().__init__()
        self.gains = gains

    def reset(self, t0, y0, y_dot0=0.0):
        pass

    def update(self, t, y, xd, xd_dot, xd_ddot, y_dot=0.0):
        u = self.gains.k * (xd - y)
        self.publish(spring_torque=u, spring_error=xd - y)
        return u


def not_a_law():
    return 0.0


class NoUpdate:
    Gains = SpringGains
    signal_names = ()

    def reset(self, t0, y0, y_dot0=0.0):
        pass
'''


def _md_doc(controller: str, **gains) -> dict:
    """A 1-DOF mass-damper tracking a sine."""
    return {"name": "plugin_md", "duration": 0.3, "physics_dt": 0.001,
            "plant": {"model": "mass_damper", "J": 1.0, "B": 0.5},
            "joints": {"link": {"controller": controller, "gains": gains,
                                "reference": {"kind": "sine", "amplitude": 0.5, "omega": 3.0}}}}


@pytest.fixture
def install(tmp_path, monkeypatch):
    """``install(dist, entry_points, package=...)``: a distribution ``dist`` 0.1 on sys.path whose package
    ``package`` (default ``<dist>_pkg``) holds ``laws.py`` = LAWS. Its modules are forgotten afterwards."""
    monkeypatch.syspath_prepend(str(tmp_path))
    packages = []

    def make(dist: str, entry_points: dict[str, str], package: str | None = None) -> str:
        package = package or f"{dist}_pkg"
        (tmp_path / package).mkdir(exist_ok=True)
        (tmp_path / package / "__init__.py").write_text("")
        (tmp_path / package / "laws.py").write_text(LAWS)
        info = tmp_path / f"{dist}-0.1.dist-info"
        info.mkdir()
        (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {dist}\nVersion: 0.1\n")
        lines = "".join(f"{name} = {value.format(pkg=package)}\n" for name, value in entry_points.items())
        (info / "entry_points.txt").write_text(f"[{controllers.ENTRY_POINT_GROUP}]\n{lines}")
        importlib.invalidate_caches()
        packages.append(package)
        return package

    yield make
    for name in list(sys.modules):
        if any(name == p or name.startswith(p + ".") for p in packages):
            del sys.modules[name]
    importlib.invalidate_caches()


def test_importlib_metadata_finds_the_distribution(install):
    install("mylaws", {"mylaw": "{pkg}.laws:Spring"})
    eps = {ep.name: ep for ep in metadata.entry_points(group="hydrosim.controllers")}
    assert eps["mylaw"].value == "mylaws_pkg.laws:Spring" and eps["mylaw"].dist.name == "mylaws"
    assert metadata.version("mylaws") == "0.1"


def test_a_registered_name_resolves_to_the_class_and_is_imported_only_then(install):
    pkg = install("mylaws", {"mylaw": "{pkg}.laws:Spring"})
    assert controllers.names()["mylaw"] == "plugin: mylaws 0.1"
    assert list(controllers.names())[:len(controllers.REGISTRY)] == list(controllers.REGISTRY)
    assert f"{pkg}.laws" not in sys.modules  # listing the names imports nothing
    cls = controllers.resolve("mylaw")
    assert f"{pkg}.laws" in sys.modules
    assert cls is sys.modules[f"{pkg}.laws"].Spring
    assert controllers.resolve("pid") is controllers.REGISTRY["pid"]
    assert controllers.resolve("controllers.pid:PID", allow_code=True) is controllers.REGISTRY["pid"]  # opted in


def test_a_scenario_naming_a_plugin_runs_and_logs_its_signals(install, tmp_path):
    install("mylaws", {"mylaw": "{pkg}.laws:Spring"})
    doc = _md_doc("mylaw", k=80.0)
    path = tmp_path / "md.toml"
    import tomli_w

    path.write_text(tomli_w.dumps(doc))
    sc = hydrosim.load(path)
    result = hydrosim.run_scenario(sc, out=tmp_path / "run", record=False)
    trace = result.trace
    assert trace.status == "complete" and len(trace) == 300
    assert set(trace.signals("link")) >= {"spring_torque", "spring_error"}
    err = trace.col("link", "ref") - trace.col("link", "q")
    np.testing.assert_array_equal(trace.col("link", "spring_error"), err)
    np.testing.assert_array_equal(trace.col("link", "spring_torque"), 80.0 * err)
    np.testing.assert_array_equal(trace.col("link", "u"), trace.col("link", "spring_torque"))
    assert np.max(np.abs(trace.col("link", "q"))) > 0.05  # the law moved the joint
    assert result.metrics["joints"]["link"]["controller"] == "mylaw"
    assert 'controller = "mylaw"' in (tmp_path / "run" / "scenario.toml").read_text()
    np.testing.assert_array_equal(read_parquet(tmp_path / "run" / "trace.parquet")["link/spring_torque"],
                                  trace.col("link", "spring_torque"))


def test_hydrosim_list_shows_plugins_beside_the_bundled_names(install, capsys):
    pkg = install("mylaws", {"mylaw": "{pkg}.laws:Spring"})
    assert main(["list"]) == 0
    line = next(x for x in capsys.readouterr().out.splitlines() if x.startswith("controllers: "))
    assert line == ("controllers: hold, pid, spo, smc, pdsmc, smcspo, pdsmcspo, mylaw (plugin: mylaws 0.1)"
                    " (or package.module:Class)")
    assert f"{pkg}.laws" not in sys.modules


def test_misspelled_names_suggest_plugins_and_ignore_case(install):
    install("mylaws", {"mylaw": "{pkg}.laws:Spring"})
    with pytest.raises(InputError, match=r"unknown controller 'MyLaww' \(did you mean 'mylaw'\?\); expected one of: "
                                         r"hold, .*, pdsmcspo, mylaw \(plugin\)"):
        from_dict(_md_doc("MyLaww"), "md.toml")
    with pytest.raises(InputError, match=r"unknown controller 'PID' \(did you mean 'pid'\?\)"):
        from_dict(_md_doc("PID"), "md.toml")
    with pytest.raises(controllers.UnknownController, match="did you mean 'mylaw'"):
        controllers.resolve("mylwa")


@pytest.mark.parametrize("value, what", [("{pkg}.laws:not_a_law", "is function"),
                                         ("{pkg}.laws:NoUpdate", "lacks update")])
def test_an_entry_point_that_is_not_a_controller_class_is_an_error_naming_it(install, value, what):
    pkg = install("badlaws", {"badlaw": value})
    entry = f"'badlaw = {value.format(pkg=pkg)}' (group hydrosim.controllers, distribution badlaws 0.1)"
    with pytest.raises(TypeError) as err:
        controllers.resolve("badlaw")
    assert entry in str(err.value) and what in str(err.value)
    with pytest.raises(InputError) as err:
        from_dict(_md_doc("badlaw"), "md.toml")
    assert "joints.link.controller" in str(err.value) and entry in str(err.value)


def test_an_entry_point_whose_module_is_missing_is_an_error_naming_it(install):
    install("badlaws", {"gone": "{pkg}.missing:Law"})
    with pytest.raises(InputError, match=r"cannot load controller 'gone': ImportError: controller plugin 'gone = "
                                         r"badlaws_pkg.missing:Law' .*distribution badlaws 0.1.*No module named"):
        from_dict(_md_doc("gone"), "md.toml")


def test_a_bundled_name_cannot_be_taken_by_a_plugin(install):
    pkg = install("clash", {"pid": "{pkg}.laws:Spring", "spring": "{pkg}.laws:Spring"})
    with pytest.warns(controllers.PluginWarning, match=r"'pid = clash_pkg.laws:Spring' .*distribution clash 0.1.* "
                                                       r"ignored: 'pid' is the bundled controller controllers.pid.PID"):
        names = controllers.names()
    assert names["pid"] == "bundled" and names["spring"] == "plugin: clash 0.1"
    assert controllers.resolve("pid") is controllers.REGISTRY["pid"]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", controllers.PluginWarning)
        sc = from_dict(_md_doc("pid", kp=10.0), "md.toml")
    assert type(hydrosim.Simulation(sc).controllers["link"]) is controllers.REGISTRY["pid"]
    assert f"{pkg}.laws" not in sys.modules


def test_a_name_two_plugins_register_is_an_error_naming_both(install):
    install("one", {"twin": "{pkg}.laws:Spring"})
    install("two", {"twin": "{pkg}.laws:Spring"})
    assert controllers.names()["twin"] in ("plugin: one 0.1, two 0.1", "plugin: two 0.1, one 0.1")
    with pytest.raises(LookupError) as err:
        controllers.resolve("twin")
    assert "'twin = one_pkg.laws:Spring'" in str(err.value) and "'twin = two_pkg.laws:Spring'" in str(err.value)
    with pytest.raises(InputError, match="registered by several plugins"):
        from_dict(_md_doc("twin"), "md.toml")


def test_import_controllers_reads_no_entry_points():
    code = textwrap.dedent("""
        from importlib import metadata
        calls = []
        real = metadata.entry_points
        metadata.entry_points = lambda **kw: calls.append(kw.get("group")) or real(**kw)
        import controllers, hydrosim.core.scenario
        controllers.resolve("pid")
        print(calls.count("hydrosim.controllers"))
    """)
    import subprocess

    from tests_support import ROOT

    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT)
    assert out.stdout.strip() == "0"
