"""Scenarios: the file's schema, loading and checks, and the servo spec built from one."""

from drake_vs.scenario.checks import ScenarioError, check_scenario, load_scenario
from drake_vs.scenario.schema import Scenario
from drake_vs.scenario.spec import assumption_1_warning, servo_spec

__all__ = ["Scenario", "ScenarioError", "assumption_1_warning", "check_scenario", "load_scenario", "servo_spec"]
