"""The unknown-parameter rule of runtime.check_unknown_overrides on a stand-in node (no DDS): what a
node is given but does not declare is an error unless the model files hold it with that value, or a
graph-wide entry holds another node's run parameter. The real nodes: test_strict_params.py."""
from types import SimpleNamespace

import pytest

from ftx8_interfaces_py.config import ConfigError, node_params
from ftx8_interfaces_py.runtime.params import GRAPH_RUN_PARAMS, RUN_PARAMS, check_unknown_overrides

from helpers.graph import ROOT

CFG = ROOT / "config"


class _Node:
    def __init__(self, fqn, declared, overrides):
        self._fqn, self.config_dir = fqn, CFG
        self._parameters = dict.fromkeys(declared)
        self._parameter_overrides = {k: SimpleNamespace(value=v) for k, v in overrides.items()}

    def get_fully_qualified_name(self):
        return self._fqn


def _flat(d, pre=""):
    for k, v in d.items():
        if isinstance(v, dict):
            yield from _flat(v, f"{pre}{k}.")
        else:
            yield f"{pre}{k}", v


def _write(tmp_path, doc):
    import yaml
    f = tmp_path / "p.yaml"
    f.write_text(yaml.safe_dump(doc))
    return f


def test_the_model_files_as_params_files_are_accepted_with_their_values(tmp_path):
    vehicle = dict(_flat(node_params(CFG / "vehicle.yaml")))
    control = dict(_flat(node_params(CFG / "control.yaml", "admittance")))
    node = _Node("/ftx8/admittance", set(RUN_PARAMS) | {"aa.Gamma_1"}, {**vehicle, **control})
    check_unknown_overrides(node, ["x", "--params-file", str(CFG / "vehicle.yaml"),
                                   "--params-file", str(CFG / "control.yaml")])


def test_an_undeclared_model_value_that_differs_from_the_files_is_refused(tmp_path):
    f = _write(tmp_path, {"/**": {"ros__parameters": {"vehicle": {"mass": 2.0}}}})
    node = _Node("/ftx8/admittance", set(RUN_PARAMS), {"vehicle.mass": 2.0})
    with pytest.raises(ConfigError, match=rf"{f}: /\*\*.ros__parameters.vehicle.mass = 2.0 given to node "
                                          r"/ftx8/admittance differs from 0.95 in the config files"):
        check_unknown_overrides(node, ["--params-file", str(f)])


def test_another_nodes_run_parameter_is_left_to_it_only_in_a_graph_wide_entry(tmp_path):
    f = _write(tmp_path, {"/**": {"ros__parameters": {"scenario": "yb", "t_end": 1.0}}})
    node = _Node("/ftx8/observer", set(RUN_PARAMS), {"scenario": "yb", "t_end": 1.0})
    check_unknown_overrides(node, ["--params-file", str(f)])
    g = _write(tmp_path, {"/**/observer": {"ros__parameters": {"scenario": "yb"}}})
    with pytest.raises(ConfigError, match=r"/\*\*/observer.ros__parameters.scenario = 'yb': unknown parameter of "
                                          r"node /ftx8/observer"):
        check_unknown_overrides(_Node("/ftx8/observer", set(RUN_PARAMS), {"scenario": "yb"}),
                                ["--params-file", str(g)])


def test_a_typo_is_refused_wherever_it_is_given(tmp_path):
    f = _write(tmp_path, {"/**": {"ros__parameters": {"hold_S": 0.5}}})
    node = _Node("/ftx8/observer", set(RUN_PARAMS), {"hold_S": 0.5})
    with pytest.raises(ConfigError, match=r"hold_S = 0.5: unknown parameter of node /ftx8/observer "
                                          r"\(did you mean hold_s"):
        check_unknown_overrides(node, ["--params-file", str(f)])
    node = _Node("/ftx8/observer", set(RUN_PARAMS), {"hold_S": 0.5})
    with pytest.raises(ConfigError, match=r"-p hold_S:=0.5 = 0.5: unknown parameter"):
        check_unknown_overrides(node, [])


def test_graph_run_params_match_what_the_nodes_declare():
    """The registry cannot import the upper layers; it must equal their lists."""
    from ftx8_control.nodes import stages
    from ftx8_interfaces_py import topics
    from ftx8_sim.nodes.bridge_node import BRIDGE_EXTRA, BridgeNode
    from ftx8_sim.nodes.sim_node import SimNode
    sim = set(SimNode.extra_run_params())
    assert set(GRAPH_RUN_PARAMS[topics.NODE_SIM]) == sim
    # the stand-in bridge declares the simulator's and its own (the hook extends, nothing is mutated)
    assert set(GRAPH_RUN_PARAMS[topics.NODE_STANDIN_BRIDGE]) == set(BridgeNode.extra_run_params()) - sim
    assert set(BRIDGE_EXTRA) == set(BridgeNode.extra_run_params()) - sim
    assert set(SimNode.extra_run_params()) == sim   # unchanged by the subclass
    for name, cls in stages.NODE_CLASSES.items():
        assert set(GRAPH_RUN_PARAMS.get(name, ())) == set(cls.extra_run_params()), name
