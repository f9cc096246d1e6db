"""The nodes declare their cores' settings as generated from the cores' dataclasses
(rsc_common.config): a default, a unit or a bound lives in one place."""

from __future__ import annotations

from rsc_common.params import specs_of


def test_the_nodes_declare_the_cores_settings_and_do_not_restate_them():
    """Each node's table holds its core's generated specs unchanged (so a default, a unit or
    a bound lives in the core's dataclass only)."""
    from rsc_controller.intensity import IntensityParams
    from rsc_controller.internal_force_controller_node import PARAMS as CONTROLLER
    from rsc_grasp_model.grasp_model_node import PARAMS as GRASP_MODEL
    from rsc_grasp_model.model import GraspModelConfig
    from rsc_sensing.contact_config import ContactEstimatorConfig
    from rsc_sensing.contact_estimator_node import PARAMS as CONTACTS
    from rsc_sensing.pze_features import FeatureConfig
    from rsc_sensing.pze_stream_node import PARAMS as PZE_STREAM
    from rsc_slip_detector.detector import DecisionConfig
    from rsc_slip_detector.slip_detector_node import PARAMS as DETECTOR

    cases = ((CONTROLLER, IntensityParams, ()), (PZE_STREAM, FeatureConfig, ()), (DETECTOR, DecisionConfig, ()),
             (CONTACTS, ContactEstimatorConfig, ("reset_after",)), (GRASP_MODEL, GraspModelConfig, ()))
    for table, core, exclude in cases:
        generated = specs_of(core, exclude=exclude)
        assert all(g in table for g in generated), core.__name__
        names = [s.name for s in table]
        assert len(names) == len(set(names)), f"{core.__name__}: a parameter is declared twice"


def test_the_graph_runner_reads_the_same_tables_without_importing_the_nodes():
    """rsc_bringup.graph parses a node's PARAMS (its generated part from the core's
    dataclass) to refuse a misspelled --set before starting anything: it must find
    exactly the names the node declares."""
    import importlib

    from rsc_bringup.graph import declared_parameters

    nodes = {("rsc_controller", "internal_force_controller"): "rsc_controller.internal_force_controller_node",
             ("rsc_sensing", "pze_stream"): "rsc_sensing.pze_stream_node",
             ("rsc_sensing", "contact_estimator"): "rsc_sensing.contact_estimator_node",
             ("rsc_slip_detector", "slip_detector"): "rsc_slip_detector.slip_detector_node",
             ("rsc_grasp_model", "grasp_model"): "rsc_grasp_model.grasp_model_node"}
    for (pkg, exe), module in nodes.items():
        table = importlib.import_module(module).PARAMS
        assert declared_parameters(pkg, exe) == tuple(s.name for s in table), exe
